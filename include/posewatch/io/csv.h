// posewatch/io/csv.h — small CSV tables: per-sample scores, losses and evaluation results.
//
// A CsvTable is a header of column names plus rows of text cells, every row as wide as the header. The writer
// quotes cells that need it (RFC 4180), formats doubles so that float32 values round-trip, and writes NaN as an
// empty cell; the reader parses RFC 4180 (quoted cells may hold commas, quotes and newlines; LF or CRLF line
// ends; a UTF-8 byte-order mark is skipped) and turns empty cells back into NaN.
//
//   io::CsvTable table({"frame", "score", "error_mm"});
//   POSEWATCH_RETURN_IF_ERROR(table.AddRow({"17", io::FormatCsvDouble(0.25), io::FormatCsvDouble(NAN)}));
//   POSEWATCH_RETURN_IF_ERROR(io::WriteCsv("out/scores.csv", table));          // atomic
//
//   POSEWATCH_ASSIGN_OR_RETURN(io::CsvTable read, io::ReadCsv("out/scores.csv"));
//   POSEWATCH_ASSIGN_OR_RETURN(std::vector<double> err, read.GetColumnDouble("error_mm"));   // [NaN]
//
// Errors: kNotFound (file or column missing; the message lists the columns present), kDataLoss (malformed CSV:
// unterminated quote, stray quote, a row of the wrong width; the message names file and line),
// kInvalidArgument (a non-numeric cell in GetColumnDouble, naming file, row, column and the text; a row of the
// wrong width in AddRow). Every message starts with the table's source path when it has one.
//
// Thread-safety: CsvTable is a value; const methods may be called concurrently.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "posewatch/base/status.h"

namespace posewatch::io {

/// Significant digits FormatCsvDouble uses by default: 9 round-trips every float32 exactly (the precision of
/// the network outputs and scores in this project); use 17 to round-trip any double.
inline constexpr int kCsvDefaultDigits = 9;

/// "%.*g" formatting in the C locale ("0.25", "1e-07", "inf", "-inf"); NaN gives "" (an empty cell).
/// `significant_digits` in [1, 17].
std::string FormatCsvDouble(double value, int significant_digits = kCsvDefaultDigits);

/// Parses a cell as written by FormatCsvDouble (or any decimal/exponent number, "nan", "inf"); surrounding
/// spaces are ignored; "" gives NaN. Returns false for anything else (including trailing text: "1.5mm").
bool ParseCsvDouble(std::string_view text, double* value);

class CsvTable {
 public:
  CsvTable() = default;
  /// `source` (usually the path read from) prefixes error messages. Duplicate column names are allowed;
  /// lookups by name find the first.
  explicit CsvTable(std::vector<std::string> columns, std::string source = "");

  const std::vector<std::string>& columns() const { return columns_; }
  int num_columns() const { return static_cast<int>(columns_.size()); }
  int64_t num_rows() const { return static_cast<int64_t>(rows_.size()); }
  const std::vector<std::vector<std::string>>& rows() const { return rows_; }
  /// Row `i` (0-based, header excluded). Throws std::out_of_range for a bad index.
  const std::vector<std::string>& row(int64_t i) const { return rows_.at(static_cast<size_t>(i)); }
  const std::string& source() const { return source_; }

  /// Appends a row of text cells. Errors: kInvalidArgument when its width differs from the header's.
  base::Status AddRow(std::vector<std::string> cells);
  /// Appends a row of numbers, each formatted with FormatCsvDouble(value, significant_digits).
  base::Status AddRowDoubles(const std::vector<double>& values, int significant_digits = kCsvDefaultDigits);

  /// Index of the first column called `name`. Errors: kNotFound listing the columns present.
  base::StatusOr<int> ColumnIndex(std::string_view name) const;
  /// The cells of a column, top to bottom. Errors: as ColumnIndex.
  base::StatusOr<std::vector<std::string>> GetColumn(std::string_view name) const;
  /// A numeric column: empty cells are NaN. Errors: kNotFound (no such column), kInvalidArgument for a
  /// non-numeric cell, e.g. "scores.csv: row 3, column 'score': expected a number, found 'n/a'" (rows are
  /// numbered from 1 after the header, as a spreadsheet shows them minus the header line).
  base::StatusOr<std::vector<double>> GetColumnDouble(std::string_view name) const;

 private:
  std::vector<std::string> columns_;
  std::vector<std::vector<std::string>> rows_;
  std::string source_;
};

/// The CSV text: header line then one line per row, '\n' line ends, a final '\n'. A cell is quoted when it
/// holds a comma, a double quote, CR or LF, or starts with a UTF-8 byte-order mark (inner quotes doubled). In a one-column table an empty cell is an
/// empty line, which ParseCsv reads back as one empty cell.
std::string SerializeCsv(const CsvTable& table);
/// Parses CSV text; `source` names it in errors and becomes the table's source(). Errors: kDataLoss.
base::StatusOr<CsvTable> ParseCsv(std::string_view text, const std::string& source);

/// Writes atomically (temp + rename). Errors: kInvalidArgument (a table without columns), kNotFound (missing
/// directory), kInternal (I/O).
base::Status WriteCsv(const std::string& path, const CsvTable& table);
/// Reads a whole file. Errors: kNotFound, kDataLoss (malformed, with file and line).
base::StatusOr<CsvTable> ReadCsv(const std::string& path);

}  // namespace posewatch::io
