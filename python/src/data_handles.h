// python/src/data_handles.h — the Python-side Dataset object, shared by data.cc, monitors.cc and eval.cc.
#pragma once

#include <memory>
#include <string>

#include "common.h"
#include "posewatch/data/dataset.h"

namespace posewatch::python {

/// posewatch.Dataset: an opened, immutable dataset plus what it was opened from (evaluate() re-opens by path).
struct DatasetHandle {
  std::shared_ptr<const data::Dataset> dataset;
  std::string path;
  data::DatasetOverrides overrides;
};

/// Dataset.open(path, **overrides).
DatasetHandle OpenDataset(const py::handle& path, const py::kwargs& kwargs);

}  // namespace posewatch::python
