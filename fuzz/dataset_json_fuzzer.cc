// Fuzzes posewatch.json dataset descriptions: the fuzzed text is written as posewatch.json in a folder that also
// holds a tiny valid dataset (dataset.npz, predictions.npz, body.npz), then LoadDatasetSpec and Dataset::Open
// read it, so that a description naming those files goes all the way through (dictionary: fuzz/dicts/json.dict).
// Properties: no crash, no exception; an error names the JSON file or the file it points to; a dataset that
// opens gives every prediction or a Status.
#include <cstdint>
#include <string>

#include "fuzz_util.h"
#include "posewatch/data/dataset.h"
#include "tiny_dataset.h"

using namespace posewatch;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool fixture = [] {
    fuzz::WriteTinyDataset(fuzz::ScratchDir());
    return true;
  }();
  (void)fixture;
  const std::string path =
      fuzz::WriteScratch("posewatch.json", std::string_view(reinterpret_cast<const char*>(data), size));
  base::StatusOr<data::DatasetSpec> spec = data::LoadDatasetSpec(path);
  if (!spec.ok()) {
    FUZZ_CHECK(spec.status().message().find(path) != std::string::npos, "error does not name the file: " +
                                                                           spec.status().ToString());
    return 0;
  }
  base::StatusOr<data::Dataset> ds = data::Dataset::Open(*spec);
  if (!ds.ok()) return 0;
  for (int64_t i = 0; i < ds->size() && ds->has_predictions(); ++i) (void)ds->prediction(i);
  (void)ds->SequenceOrder();
  return 0;
}
