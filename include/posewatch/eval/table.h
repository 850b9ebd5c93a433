// posewatch/eval/table.h — a results table as data: grouped columns, rows of formatted cells, best per column.
//
// Tables are built once (EvaluationResults::Tables) and rendered twice: as Markdown here and as HTML by
// report::ReportBuilder. Each cell carries its display text and the number it shows (rounded as displayed), so
// "best value per column" is decided on what the reader sees: ties at display precision are all best, rows
// with compete = false (the oracle) are never best, and NaN ("n/a") is never best.
//
//   eval::Table t;
//   t.title = "Table I — loss correlation";
//   t.columns = {{"studio", "", "MPJPE", eval::Better::kHigher}};
//   t.rows = {{"atom", {eval::NumberCell(0.671, 2)}}, {"canny", {eval::NumberCell(0.19, 2)}}};
//   std::string md = t.ToMarkdown();     // "| atom | **0.67** |" ...
//
// Thread-safety: a value type; const methods are safe to call concurrently.
#pragma once

#include <string>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/eval/correlation.h"

namespace posewatch::eval {

/// Which direction of a column is better (kNone: no best marking).
enum class Better { kNone, kHigher, kLower };

/// A column with up to two levels of grouping above its name (the paper's Table III has three header rows:
/// dataset, loss, avg/max). Adjacent columns with equal group (and subgroup) are merged in HTML; Markdown shows
/// "group: subgroup name".
struct TableColumn {
  std::string group;     ///< e.g. dataset name "studio"; "" = none
  std::string subgroup;  ///< e.g. "MPJPE" in Table III; "" = none
  std::string name;      ///< e.g. "MPJPE" or "avg ↓"
  Better better = Better::kNone;

  /// "group: subgroup name" without the empty parts (the Markdown header).
  std::string FullName() const;
};

struct TableCell {
  std::string text;     ///< what is shown ("0.67", "12.5%", "n/a", "0.61 [0.55, 0.66]")
  double value = kNaN;  ///< the number shown, rounded as displayed; NaN = not comparable
};

struct TableRow {
  std::string label;
  std::vector<TableCell> cells;  ///< one per column
  bool compete = true;           ///< false: never marked best (reference rows such as the oracle)
};

struct Table {
  std::string id;       ///< short anchor, e.g. "table1" (HTML id; [a-z0-9_-])
  std::string title;    ///< e.g. "Table I — Loss correlation (Pearson r)"
  std::string note;     ///< one paragraph under the table (sign convention, units); may be empty
  std::string row_header = "Method";
  std::vector<TableColumn> columns;
  std::vector<TableRow> rows;

  /// Errors: kInvalidArgument when a row's cell count differs from the column count (naming the row).
  base::Status Validate() const;
  /// best[r][c]: cell (r, c) holds the best value of its column (see file comment). Requires Validate().
  std::vector<std::vector<bool>> BestCells() const;
  /// "### title", a pipe table with TableColumn::FullName() headers, best cells in **bold**, then the note.
  /// Pipes in text are escaped. Requires Validate() (throws std::invalid_argument otherwise).
  std::string ToMarkdown() const;
};

/// "n/a" for NaN, else fixed with `decimals` digits. Negative zero prints as "0.00".
std::string FormatNumber(double value, int decimals);
/// A cell showing `value` with `decimals` digits (value rounded to match), `suffix` appended (e.g. "%").
/// NaN shows "n/a" (no suffix, not comparable); ±inf shows "∞" / "−∞" with the suffix and stays comparable.
TableCell NumberCell(double value, int decimals, const std::string& suffix = "");
/// A cell showing "estimate [lo, hi]" (or "estimate" when the interval is NaN); the value is the estimate.
TableCell IntervalCell(double estimate, double lo, double hi, int decimals);
/// A text cell without a value.
TableCell TextCell(std::string text);

}  // namespace posewatch::eval
