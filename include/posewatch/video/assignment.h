// posewatch/video/assignment.h — optimal assignment (the Hungarian / Kuhn–Munkres algorithm) for matching tracks
// to detections.
//
//   // cost[r][c]: cost of giving row r (a track) column c (a detection); rectangular is fine.
//   std::vector<int> col_of_row = video::SolveAssignment({{4, 1, 3}, {2, 0, 5}, {3, 2, 2}});   // {1, 0, 2}, cost 5
//   // Among tied optima any one may be returned: the total cost is what is guaranteed.
//
// Every row is assigned to a distinct column when rows <= columns; otherwise the columns are assigned to
// distinct rows and the remaining rows get -1. The total cost of the returned assignment is minimal over all
// such assignments (O(n^2 m) shortest augmenting paths, Jonker–Volgenant style potentials). Infeasible pairs
// are expressed with a large finite cost by the caller (e.g. kInfeasibleCost), and filtered after solving.
//
// Thread-safety: pure function.
#pragma once

#include <vector>

namespace posewatch::video {

/// A cost that marks a pair as not allowed; an optimal solution only uses it when nothing else is possible.
inline constexpr double kInfeasibleCost = 1e9;

/// For each row, the column assigned to it, or -1. `cost` is [rows][cols], every row of equal length, values
/// finite. Throws std::invalid_argument for ragged rows or non-finite costs (a programming error).
std::vector<int> SolveAssignment(const std::vector<std::vector<double>>& cost);

}  // namespace posewatch::video
