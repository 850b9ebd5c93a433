#include "posewatch/eval/table.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>

namespace posewatch::eval {
namespace {

std::string EscapePipes(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '|') out += "\\|";
    else if (c == '\n') out += ' ';
    else out += c;
  }
  return out;
}

}  // namespace

std::string TableColumn::FullName() const {
  std::string tail = subgroup;
  if (!name.empty()) tail += (tail.empty() ? "" : " ") + name;
  if (group.empty()) return tail;
  return tail.empty() ? group : group + ": " + tail;
}

base::Status Table::Validate() const {
  for (char c : id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
    if (!ok) return base::InvalidArgumentError("Table.id '" + id + "' may contain only [a-z0-9_-]");
  }
  for (const TableRow& row : rows) {
    if (row.cells.size() != columns.size()) {
      return base::InvalidArgumentError("table '" + title + "': row '" + row.label + "' has " +
                                        std::to_string(row.cells.size()) + " cells, expected " +
                                        std::to_string(columns.size()) + " (one per column)");
    }
  }
  return base::Status::Ok();
}

std::vector<std::vector<bool>> Table::BestCells() const {
  std::vector<std::vector<bool>> best(rows.size(), std::vector<bool>(columns.size(), false));
  for (size_t c = 0; c < columns.size(); ++c) {
    if (columns[c].better == Better::kNone) continue;
    const bool higher = columns[c].better == Better::kHigher;
    double top = kNaN;
    for (const TableRow& row : rows) {
      if (!row.compete || c >= row.cells.size()) continue;
      const double v = row.cells[c].value;
      if (std::isnan(v)) continue;
      if (std::isnan(top) || (higher ? v > top : v < top)) top = v;
    }
    if (std::isnan(top)) continue;
    for (size_t r = 0; r < rows.size(); ++r) {
      if (rows[r].compete && c < rows[r].cells.size() && rows[r].cells[c].value == top) best[r][c] = true;
    }
  }
  return best;
}

std::string Table::ToMarkdown() const {
  const base::Status st = Validate();
  if (!st.ok()) throw std::invalid_argument(st.message());
  const std::vector<std::vector<bool>> best = BestCells();
  std::string md;
  if (!title.empty()) md += "### " + EscapePipes(title) + "\n\n";
  md += "| " + EscapePipes(row_header) + " |";
  for (const TableColumn& col : columns) md += " " + EscapePipes(col.FullName()) + " |";
  md += "\n|---|";
  for (size_t c = 0; c < columns.size(); ++c) md += "---:|";
  md += "\n";
  for (size_t r = 0; r < rows.size(); ++r) {
    md += "| " + EscapePipes(rows[r].label) + " |";
    for (size_t c = 0; c < columns.size(); ++c) {
      const std::string text = EscapePipes(rows[r].cells[c].text);
      md += " " + (best[r][c] ? "**" + text + "**" : text) + " |";
    }
    md += "\n";
  }
  if (!note.empty()) md += "\n" + note + "\n";
  return md;
}

std::string FormatNumber(double value, int decimals) {
  if (std::isnan(value)) return "n/a";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, value);
  std::string s = buf;
  if (s[0] == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);  // "-0.00" -> "0.00"
  return s;
}

TableCell NumberCell(double value, int decimals, const std::string& suffix) {
  TableCell cell;
  if (std::isnan(value)) {
    cell.text = "n/a";
    return cell;
  }
  if (std::isinf(value)) {  // comparable (an improvement from 0 is the best possible), shown as a symbol
    cell.value = value;
    cell.text = std::string(value > 0 ? "∞" : "−∞") + suffix;
    return cell;
  }
  const std::string shown = FormatNumber(value, decimals);
  cell.value = std::strtod(shown.c_str(), nullptr);  // exactly the number the reader sees
  cell.text = shown + suffix;
  return cell;
}

TableCell IntervalCell(double estimate, double lo, double hi, int decimals) {
  TableCell cell = NumberCell(estimate, decimals);
  if (std::isfinite(estimate) && std::isfinite(lo) && std::isfinite(hi)) {
    cell.text += " [" + FormatNumber(lo, decimals) + ", " + FormatNumber(hi, decimals) + "]";
  }
  return cell;
}

TableCell TextCell(std::string text) {
  TableCell cell;
  cell.text = std::move(text);
  return cell;
}

}  // namespace posewatch::eval
