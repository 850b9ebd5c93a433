#include "posewatch/pipeline/losses_table.h"

#include <utility>

#include "posewatch/io/csv.h"

namespace posewatch::pipeline {
namespace {

// The loss columns (all but "index") and the field each one holds.
constexpr std::pair<const char*, double data::TrueLosses::*> kLossFields[] = {
    {"mask_iou", &data::TrueLosses::mask_iou},
    {"mpjpe_mm", &data::TrueLosses::mpjpe_mm},
    {"rec_mm", &data::TrueLosses::rec_mm},
    {"shape_mm", &data::TrueLosses::shape_mm}};

}  // namespace

base::Status WriteLossesCsv(const std::string& path, const std::vector<data::TrueLosses>& per_sample) {
  io::CsvTable table({std::begin(kLossesColumns), std::end(kLossesColumns)}, path);
  for (size_t i = 0; i < per_sample.size(); ++i) {
    const data::TrueLosses& l = per_sample[i];
    std::vector<double> row = {static_cast<double>(i)};
    for (const auto& [column, field] : kLossFields) row.push_back(l.*field);
    POSEWATCH_RETURN_IF_ERROR(table.AddRowDoubles(row));
  }
  return io::WriteCsv(path, table);
}

base::StatusOr<std::vector<data::TrueLosses>> ReadLossesCsv(const std::string& path, int64_t num_samples) {
  POSEWATCH_ASSIGN_OR_RETURN(io::CsvTable t, io::ReadCsv(path));
  if (t.num_rows() != num_samples) {
    return base::InvalidArgumentError(path + ": has " + std::to_string(t.num_rows()) + " rows, the dataset has " +
                                      std::to_string(num_samples) + " samples");
  }
  std::vector<data::TrueLosses> per_sample(static_cast<size_t>(num_samples));
  for (const auto& [column, field] : kLossFields) {
    POSEWATCH_ASSIGN_OR_RETURN(std::vector<double> v, t.GetColumnDouble(column));
    for (size_t i = 0; i < per_sample.size(); ++i) per_sample[i].*field = v[i];
  }
  return per_sample;
}

}  // namespace posewatch::pipeline
