#include "posewatch/video/assignment.h"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace posewatch::video {

namespace {

// Minimum-cost assignment of n rows into m >= n columns (a[1..n][1..m], 1-based), by shortest augmenting paths
// with row/column potentials (the O(n^2 m) formulation of the Hungarian algorithm). Returns, per row, its column.
std::vector<int> SolveRowsIntoColumns(const std::vector<std::vector<double>>& a, int n, int m) {
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> u(n + 1, 0.0), v(m + 1, 0.0);
  std::vector<int> p(m + 1, 0), way(m + 1, 0);  // p[j]: row matched to column j (0 = none)
  for (int i = 1; i <= n; ++i) {
    p[0] = i;
    int j0 = 0;
    std::vector<double> minv(m + 1, inf);
    std::vector<char> used(m + 1, 0);
    do {
      used[j0] = 1;
      const int i0 = p[j0];
      double delta = inf;
      int j1 = 0;
      for (int j = 1; j <= m; ++j) {
        if (used[j]) continue;
        const double cur = a[i0 - 1][j - 1] - u[i0] - v[j];
        if (cur < minv[j]) {
          minv[j] = cur;
          way[j] = j0;
        }
        if (minv[j] < delta) {
          delta = minv[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= m; ++j) {
        if (used[j]) {
          u[p[j]] += delta;
          v[j] -= delta;
        } else {
          minv[j] -= delta;
        }
      }
      j0 = j1;
    } while (p[j0] != 0);
    do {
      const int j1 = way[j0];
      p[j0] = p[j1];
      j0 = j1;
    } while (j0 != 0);
  }
  std::vector<int> col_of_row(n, -1);
  for (int j = 1; j <= m; ++j) {
    if (p[j] != 0) col_of_row[p[j] - 1] = j - 1;
  }
  return col_of_row;
}

}  // namespace

std::vector<int> SolveAssignment(const std::vector<std::vector<double>>& cost) {
  const int rows = static_cast<int>(cost.size());
  if (rows == 0) return {};
  const int cols = static_cast<int>(cost[0].size());
  for (const auto& r : cost) {
    if (static_cast<int>(r.size()) != cols) throw std::invalid_argument("SolveAssignment: ragged cost matrix");
    for (double c : r) {
      if (!std::isfinite(c)) throw std::invalid_argument("SolveAssignment: non-finite cost");
    }
  }
  if (cols == 0) return std::vector<int>(rows, -1);
  if (rows <= cols) return SolveRowsIntoColumns(cost, rows, cols);
  // More rows than columns: solve the transpose and invert.
  std::vector<std::vector<double>> t(cols, std::vector<double>(rows));
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) t[c][r] = cost[r][c];
  }
  const std::vector<int> row_of_col = SolveRowsIntoColumns(t, cols, rows);
  std::vector<int> col_of_row(rows, -1);
  for (int c = 0; c < cols; ++c) {
    if (row_of_col[c] >= 0) col_of_row[row_of_col[c]] = c;
  }
  return col_of_row;
}

}  // namespace posewatch::video
