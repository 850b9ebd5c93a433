// Fuzzes the CSV reader (ParseCsv) and the writer's round trip.
// Two modes, chosen by the first byte:
//   even: the rest is CSV text. ParseCsv must not crash; a parsed table serialises (SerializeCsv) to text that
//         parses back to the same columns and cells; every cell GetColumnDouble accepts formats back
//         (FormatCsvDouble, 17 digits) to the same double.
//   odd:  the rest is cells separated by '\x1f' (unit separator) and rows by '\x1e' (record separator): the
//         table built from them must round-trip write -> read exactly — every value, including a first cell
//         that starts with a UTF-8 byte-order mark (the reader skips a BOM at the start of the file).
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "fuzz_util.h"
#include "posewatch/io/csv.h"

using namespace posewatch;

namespace {

void CheckRoundTrip(const io::CsvTable& table) {
  if (table.num_columns() == 0) return;  // WriteCsv refuses tables without columns
  const std::string text = io::SerializeCsv(table);
  base::StatusOr<io::CsvTable> back = io::ParseCsv(text, "roundtrip.csv");
  FUZZ_CHECK(back.ok(), back.status().ToString());
  FUZZ_CHECK(back->columns() == table.columns(), "header changed in write -> read");
  FUZZ_CHECK(back->rows() == table.rows(), "cells changed in write -> read");
}

std::vector<std::string> SplitOn(std::string_view s, char sep) {
  std::vector<std::string> out;
  size_t start = 0;
  for (size_t i = 0; i <= s.size(); ++i) {
    if (i == s.size() || s[i] == sep) {
      out.emplace_back(s.substr(start, i - start));
      start = i + 1;
    }
  }
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string_view rest(reinterpret_cast<const char*>(data) + 1, size - 1);
  if ((data[0] & 1) == 0) {
    base::StatusOr<io::CsvTable> table = io::ParseCsv(rest, "fuzz.csv");
    if (!table.ok()) return 0;
    CheckRoundTrip(*table);
    for (const std::string& column : table->columns()) {
      base::StatusOr<std::vector<double>> values = table->GetColumnDouble(column);
      if (!values.ok()) continue;
      for (double v : *values) {
        double w = 0;
        FUZZ_CHECK(io::ParseCsvDouble(io::FormatCsvDouble(v, 17), &w), "FormatCsvDouble output does not parse");
        FUZZ_CHECK((std::isnan(v) && std::isnan(w)) || v == w, "a double changed in format -> parse");
      }
    }
    return 0;
  }
  std::vector<std::vector<std::string>> rows;
  for (const std::string& line : SplitOn(rest, '\x1e')) rows.push_back(SplitOn(line, '\x1f'));
  io::CsvTable table(rows.front());
  for (size_t r = 1; r < rows.size(); ++r) {
    rows[r].resize(rows.front().size());  // pad or cut to the header's width
    FUZZ_CHECK(table.AddRow(rows[r]).ok(), "AddRow refused a row of the header's width");
  }
  CheckRoundTrip(table);
  return 0;
}
