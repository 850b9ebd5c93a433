#include "posewatch/io/csv.h"

#include <charconv>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "posewatch/base/file.h"

namespace posewatch::io {
namespace {

using base::DataLossError;
using base::InvalidArgumentError;
using base::NotFoundError;
using base::Status;
using base::StatusOr;

std::string Prefix(const std::string& source) { return source.empty() ? std::string() : source + ": "; }

bool NeedsQuotes(const std::string& cell) {
  // A leading UTF-8 byte-order mark is quoted too: unquoted as the file's first cell, ParseCsv would skip it as
  // the file's BOM (found by fuzz/csv_fuzzer.cc's round-trip check).
  return cell.find_first_of(",\"\r\n") != std::string::npos || cell.rfind("\xEF\xBB\xBF", 0) == 0;
}

void AppendCell(const std::string& cell, std::string* out) {
  if (!NeedsQuotes(cell)) {
    *out += cell;
    return;
  }
  out->push_back('"');
  for (char c : cell) {
    if (c == '"') out->push_back('"');
    out->push_back(c);
  }
  out->push_back('"');
}

void AppendRecord(const std::vector<std::string>& cells, std::string* out) {
  for (size_t i = 0; i < cells.size(); ++i) {
    if (i > 0) out->push_back(',');
    AppendCell(cells[i], out);
  }
  out->push_back('\n');
}

std::string ShowText(std::string_view text) {
  constexpr size_t kMax = 60;
  std::string out(text.substr(0, kMax));
  if (text.size() > kMax) out += "...";
  return "'" + out + "'";
}

}  // namespace

std::string FormatCsvDouble(double value, int significant_digits) {
  if (significant_digits < 1 || significant_digits > 17) {
    throw std::invalid_argument("FormatCsvDouble: significant_digits must be in [1, 17], got " +
                                std::to_string(significant_digits));
  }
  if (std::isnan(value)) return "";
  char buf[64];
  // std::to_chars with a precision formats as printf("%.*g") in the C locale, whatever the host's locale.
  const auto result = std::to_chars(buf, buf + sizeof(buf), value, std::chars_format::general, significant_digits);
  return std::string(buf, result.ptr);
}

bool ParseCsvDouble(std::string_view text, double* value) {
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t')) text.remove_suffix(1);
  if (text.empty()) {
    *value = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  if (text.front() == '+') {
    text.remove_prefix(1);
    if (text.empty() || text.front() == '-' || text.front() == '+') return false;
  }
  double v = 0;
  const auto result = std::from_chars(text.data(), text.data() + text.size(), v);
  // Out-of-range literals (1e999) are refused: a number that cannot be represented is not silently clamped.
  if (result.ec != std::errc() || result.ptr != text.data() + text.size()) return false;
  *value = v;
  return true;
}

CsvTable::CsvTable(std::vector<std::string> columns, std::string source)
    : columns_(std::move(columns)), source_(std::move(source)) {}

Status CsvTable::AddRow(std::vector<std::string> cells) {
  if (cells.size() != columns_.size()) {
    return InvalidArgumentError(Prefix(source_) + "row has " + std::to_string(cells.size()) + " cells, the header has " +
                                std::to_string(columns_.size()) + " columns");
  }
  rows_.push_back(std::move(cells));
  return Status::Ok();
}

Status CsvTable::AddRowDoubles(const std::vector<double>& values, int significant_digits) {
  std::vector<std::string> cells;
  cells.reserve(values.size());
  for (double v : values) cells.push_back(FormatCsvDouble(v, significant_digits));
  return AddRow(std::move(cells));
}

StatusOr<int> CsvTable::ColumnIndex(std::string_view name) const {
  for (size_t i = 0; i < columns_.size(); ++i) {
    if (columns_[i] == name) return static_cast<int>(i);
  }
  std::string present;
  for (size_t i = 0; i < columns_.size(); ++i) present += (i ? ", " : "") + columns_[i];
  return NotFoundError(Prefix(source_) + "no column '" + std::string(name) + "'; columns present: " +
                       (present.empty() ? "(none)" : present));
}

StatusOr<std::vector<std::string>> CsvTable::GetColumn(std::string_view name) const {
  POSEWATCH_ASSIGN_OR_RETURN(int c, ColumnIndex(name));
  std::vector<std::string> out;
  out.reserve(rows_.size());
  for (const auto& r : rows_) out.push_back(r[static_cast<size_t>(c)]);
  return out;
}

StatusOr<std::vector<double>> CsvTable::GetColumnDouble(std::string_view name) const {
  POSEWATCH_ASSIGN_OR_RETURN(int c, ColumnIndex(name));
  std::vector<double> out(rows_.size());
  for (size_t r = 0; r < rows_.size(); ++r) {
    const std::string& cell = rows_[r][static_cast<size_t>(c)];
    if (!ParseCsvDouble(cell, &out[r])) {
      return InvalidArgumentError(Prefix(source_) + "row " + std::to_string(r + 1) + ", column '" +
                                  std::string(name) + "': expected a number, found " + ShowText(cell));
    }
  }
  return out;
}

std::string SerializeCsv(const CsvTable& table) {
  std::string out;
  AppendRecord(table.columns(), &out);
  for (const auto& row : table.rows()) AppendRecord(row, &out);
  return out;
}

namespace {

// The steps of ParseCsv: a cell at a time, then the records into a table.

// True at a cell's end: a separator, a line end ("\n" or "\r\n") or the end of the text.
bool AtCellEnd(std::string_view text, size_t i) {
  const size_t n = text.size();
  return !(i < n && text[i] != ',' && text[i] != '\n' && !(text[i] == '\r' && i + 1 < n && text[i + 1] == '\n'));
}

// A quoted cell from its opening quote at *i: doubled quotes are one, line ends are kept (counted in *line).
Status ReadQuotedCell(std::string_view text, const std::string& prefix, size_t* i, int64_t* line, std::string* cell) {
  const size_t n = text.size();
  const int64_t quote_line = *line;
  ++*i;
  while (true) {
    if (*i >= n) {
      return DataLossError(prefix + "line " + std::to_string(quote_line) + ": unterminated quoted cell");
    }
    if (text[*i] == '"') {
      if (*i + 1 < n && text[*i + 1] == '"') {
        cell->push_back('"');
        *i += 2;
        continue;
      }
      ++*i;
      break;
    }
    if (text[*i] == '\n') ++*line;
    cell->push_back(text[*i]);
    ++*i;
  }
  if (!AtCellEnd(text, *i)) {
    return DataLossError(prefix + "line " + std::to_string(*line) +
                         ": unexpected text after a closing quote (a quoted cell must end at ',' or the line end)");
  }
  return Status::Ok();
}

// An unquoted cell from *i to its end; a quote inside it is an error.
Status ReadUnquotedCell(std::string_view text, const std::string& prefix, int64_t line, size_t* i,
                        std::string* cell) {
  while (!AtCellEnd(text, *i)) {
    if (text[*i] == '"') {
      return DataLossError(prefix + "line " + std::to_string(line) +
                           ": double quote inside an unquoted cell (quote the whole cell and double the quote)");
    }
    cell->push_back(text[*i]);
    ++*i;
  }
  return Status::Ok();
}

// The first record is the header; every other must have its width.
StatusOr<CsvTable> TableFromRecords(std::vector<std::vector<std::string>> records,
                                    const std::vector<int64_t>& record_lines, const std::string& source,
                                    const std::string& prefix) {
  CsvTable table(std::move(records.front()), source);
  const size_t width = table.columns().size();
  for (size_t r = 1; r < records.size(); ++r) {
    if (records[r].size() != width) {
      return DataLossError(prefix + "line " + std::to_string(record_lines[r]) + ": expected " + std::to_string(width) +
                           " cells (the header's width), found " + std::to_string(records[r].size()));
    }
    POSEWATCH_RETURN_IF_ERROR(table.AddRow(std::move(records[r])));
  }
  return table;
}

}  // namespace

StatusOr<CsvTable> ParseCsv(std::string_view text, const std::string& source) {
  const std::string prefix = Prefix(source);
  if (text.size() >= 3 && text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // UTF-8 BOM
  if (text.empty()) return DataLossError(prefix + "empty file, expected a CSV header line");

  std::vector<std::vector<std::string>> records;
  std::vector<int64_t> record_lines;  // physical line where each record starts (1-based)
  std::vector<std::string> record;
  std::string cell;
  int64_t line = 1;
  int64_t record_line = 1;
  size_t i = 0;
  const size_t n = text.size();
  const auto end_record = [&]() {
    record.push_back(std::move(cell));
    cell.clear();
    records.push_back(std::move(record));
    record.clear();
    // Every record has the header's width (checked below): one allocation of that size per row, not the
    // doubling growth's five (and 16 slots for 10 cells), which bench_io's million-cell row paid.
    record.reserve(records.front().size());
    record_lines.push_back(record_line);
  };
  while (i < n) {
    if (text[i] == '"') {
      POSEWATCH_RETURN_IF_ERROR(ReadQuotedCell(text, prefix, &i, &line, &cell));
    } else {
      POSEWATCH_RETURN_IF_ERROR(ReadUnquotedCell(text, prefix, line, &i, &cell));
    }
    // At a separator, a line end or the end of the text.
    if (i >= n) {
      end_record();
      break;
    }
    if (text[i] == ',') {
      record.push_back(std::move(cell));
      cell.clear();
      ++i;
      if (i >= n) {  // "a,b," at the very end: the last cell is empty
        end_record();
        break;
      }
      continue;
    }
    i += text[i] == '\r' ? 2 : 1;
    end_record();
    ++line;
    record_line = line;
  }
  return TableFromRecords(std::move(records), record_lines, source, prefix);
}

Status WriteCsv(const std::string& path, const CsvTable& table) {
  if (table.num_columns() == 0) return InvalidArgumentError(path + ": refusing to write a CSV table without columns");
  return base::WriteFileAtomically(path, SerializeCsv(table));
}

StatusOr<CsvTable> ReadCsv(const std::string& path) {
  POSEWATCH_ASSIGN_OR_RETURN(std::string text, base::ReadFileToString(path));
  return ParseCsv(text, path);
}

}  // namespace posewatch::io
