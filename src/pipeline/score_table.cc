// src/pipeline/score_table.cc — the score table, its CSV writer and reader (pipeline/score_table.h).
#include "posewatch/pipeline/score_table.h"

#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>
#include <string_view>

#include "posewatch/base/file.h"

namespace posewatch::pipeline {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::string_view kBadnessSuffix = "_badness";

bool AllNaN(const std::vector<double>& v) {
  for (double x : v) {
    if (std::isfinite(x)) return false;
  }
  return true;
}

}  // namespace

io::CsvTable ScoreTable::ToCsvTable() const {
  std::vector<std::string> columns = {"index"};
  for (const std::string& m : monitors) {
    for (const char* s : kScoreColumnSuffixes) columns.push_back(m + s);
  }
  if (has_decisions) {
    columns.push_back("decision");
    columns.push_back("decision_reason");
  }
  io::CsvTable table(std::move(columns));
  std::vector<std::string> cells;
  for (const ScoreRow& row : rows) {
    cells.clear();
    cells.push_back(std::to_string(row.index));
    for (size_t k = 0; k < monitors.size(); ++k) {
      const monitors::MonitorOutput* o = k < row.outputs.size() ? &row.outputs[k] : nullptr;
      const bool valid = o != nullptr && o->valid;
      cells.push_back(io::FormatCsvDouble(valid ? o->badness : kNaN));
      cells.push_back(valid ? "1" : "0");
      cells.push_back(io::FormatCsvDouble(o != nullptr ? o->time_ms : kNaN));
      cells.push_back(io::FormatCsvDouble(o != nullptr ? o->predicted.mask_iou : kNaN));
      cells.push_back(io::FormatCsvDouble(o != nullptr ? o->predicted.mpjpe_mm : kNaN));
      cells.push_back(io::FormatCsvDouble(o != nullptr ? o->predicted.rec_mm : kNaN));
      cells.push_back(io::FormatCsvDouble(o != nullptr ? o->predicted.shape_mm : kNaN));
    }
    if (has_decisions) {
      cells.push_back(std::string(ToString(row.decision)));
      cells.push_back(row.decision_reason);
    }
    base::Status s = table.AddRow(cells);
    if (!s.ok()) throw std::logic_error(s.ToString());  // widths are equal by construction
  }
  return table;
}

std::string ScoreTable::ToCsvText() const {
  std::string text;
  if (shard.has_value()) text = shard->ToLine() + "\n";
  // Exactly what io::WriteCsv writes, so that an unsharded table and merged shards are the same bytes.
  text += io::SerializeCsv(ToCsvTable());
  return text;
}

base::Status ScoreTable::WriteCsv(const std::string& path) const {
  return base::WriteFileAtomically(path, ToCsvText());
}

std::vector<std::string> ScoreTable::InvalidSummary() const {
  std::vector<std::string> lines;
  for (size_t k = 0; k < monitors.size(); ++k) {
    std::map<std::string, int64_t> reasons;
    int64_t invalid = 0;
    for (const ScoreRow& row : rows) {
      if (k < row.outputs.size() && !row.outputs[k].valid) {
        ++invalid;
        ++reasons[row.outputs[k].reason];
      }
    }
    if (invalid == 0) continue;
    auto top = reasons.begin();
    for (auto it = reasons.begin(); it != reasons.end(); ++it) {
      if (it->second > top->second) top = it;
    }
    lines.push_back(monitors[k] + ": " + std::to_string(invalid) + " of " + std::to_string(rows.size()) +
                    " invalid (most often: " + top->first + ")");
  }
  return lines;
}

base::StatusOr<ScoreCsv> ReadScoreCsv(const std::string& path, int64_t expected_rows) {
  POSEWATCH_ASSIGN_OR_RETURN(std::string text, base::ReadFileToString(path));
  if (LooksLikeScoreShard(text)) {
    return base::InvalidArgumentError(path + ": is one shard of `posewatch score --shard K/N` (its first line is "
                                      "the shard metadata); join the shards with `posewatch merge-scores --out "
                                      "FILE.csv SHARD.csv...` first");
  }
  POSEWATCH_ASSIGN_OR_RETURN(io::CsvTable table, io::ParseCsv(text, path));
  const int64_t n = table.num_rows();
  if (expected_rows >= 0 && n != expected_rows) {
    return base::InvalidArgumentError(path + ": has " + std::to_string(n) + " rows, the dataset has " +
                                      std::to_string(expected_rows) + " samples (scores from another dataset?)");
  }
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<double> index, table.GetColumnDouble("index"));
  for (int64_t i = 0; i < n; ++i) {
    if (index[static_cast<size_t>(i)] != static_cast<double>(i)) {
      return base::InvalidArgumentError(path + ": row " + std::to_string(i + 1) + ": column 'index' is " +
                                        io::FormatCsvDouble(index[static_cast<size_t>(i)]) + ", expected " +
                                        std::to_string(i) + " (rows must be in dataset index order)");
    }
  }
  ScoreCsv out;
  out.rows = n;
  for (const std::string& col : table.columns()) {
    if (col.size() <= kBadnessSuffix.size() ||
        col.compare(col.size() - kBadnessSuffix.size(), kBadnessSuffix.size(), kBadnessSuffix) != 0) {
      continue;
    }
    ScoreCsvMonitor m;
    m.name = col.substr(0, col.size() - kBadnessSuffix.size());
    POSEWATCH_ASSIGN_OR_RETURN(m.badness, table.GetColumnDouble(col));
    if (table.ColumnIndex(m.name + "_valid").ok()) {
      POSEWATCH_ASSIGN_OR_RETURN(std::vector<double> v, table.GetColumnDouble(m.name + "_valid"));
      m.valid.resize(v.size());
      for (size_t i = 0; i < v.size(); ++i) m.valid[i] = v[i] != 0 && std::isfinite(v[i]) ? 1 : 0;
    }
    if (table.ColumnIndex(m.name + "_ms").ok()) {
      POSEWATCH_ASSIGN_OR_RETURN(m.time_ms, table.GetColumnDouble(m.name + "_ms"));
    }
    for (size_t p = 0; p < m.predicted.size(); ++p) {
      const std::string column = m.name + kPredictedLossSuffixes[p];
      if (!table.ColumnIndex(column).ok()) continue;
      POSEWATCH_ASSIGN_OR_RETURN(std::vector<double> v, table.GetColumnDouble(column));
      if (!AllNaN(v)) m.predicted[p] = std::move(v);
    }
    out.monitors.push_back(std::move(m));
  }
  if (out.monitors.empty()) {
    return base::InvalidArgumentError(path + ": no '<monitor>_badness' column; is this a `posewatch score` CSV?");
  }
  return out;
}

}  // namespace posewatch::pipeline
