// python/src/monitors_handles.h — the Python-side monitor objects, shared by monitors.cc and eval.cc.
#pragma once

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "common.h"
#include "posewatch/monitors/monitor.h"
#include "posewatch/pipeline/score_dataset.h"
#include "posewatch/monitors/suite.h"

namespace posewatch::python {

/// posewatch.StreamState: one stream's memory; `mutex` serialises calls that share it (the GIL is released).
struct StreamStateHandle {
  monitors::StreamState state;
  std::mutex mutex;
};

/// posewatch.MonitorSuite: immutable, shared by every call and thread.
struct SuiteHandle {
  std::shared_ptr<const monitors::MonitorSuite> suite;
};

/// posewatch.ScoreTable: the C++ table (for write_csv) and its columns as numpy arrays, in CSV column order.
struct ScoreTableHandle {
  std::shared_ptr<const pipeline::ScoreTable> table;
  std::vector<std::string> columns;
  py::dict arrays;
};

}  // namespace posewatch::python
