// Fuzzes the score-CSV reader of `posewatch evaluate` (pipeline::LoadStudyDataset reading `posewatch score`
// output) against the tiny 6-sample dataset, with a valid losses CSV. The first input byte picks which file is
// fuzzed: even = the scores CSV, odd = the losses CSV (the other one stays valid).
// Properties: no crash, no exception; an error names a file (the CSV, or the dataset it does not fit).
#include <cstdint>
#include <string>

#include "fuzz_util.h"
#include "posewatch/data/dataset.h"
#include "posewatch/pipeline/study.h"
#include "tiny_dataset.h"

using namespace posewatch;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const data::Dataset* dataset = [] {
    fuzz::WriteTinyDataset(fuzz::ScratchDir());
    data::DatasetSpec spec;
    spec.name = "fuzz";
    spec.dataset_npz = fuzz::ScratchDir() + "/dataset.npz";
    spec.predictions = fuzz::ScratchDir() + "/predictions.npz";
    spec.body_model = fuzz::ScratchDir() + "/body.npz";
    base::StatusOr<data::Dataset> ds = data::Dataset::Open(spec);
    FUZZ_CHECK(ds.ok(), ds.status().ToString());
    return new data::Dataset(std::move(ds).value());
  }();
  if (size == 0) return 0;
  const bool fuzz_losses = (data[0] & 1) != 0;
  const std::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
  pipeline::StudyInput input;
  input.data = fuzz::ScratchDir();
  const std::string fuzzed = fuzz::WriteScratch(fuzz_losses ? "fuzz_losses.csv" : "fuzz_scores.csv", text);
  input.scores = {fuzz_losses ? fuzz::ScratchDir() + "/scores.csv" : fuzzed};
  input.losses = fuzz_losses ? fuzzed : fuzz::ScratchDir() + "/losses.csv";
  pipeline::StudyOptions options;
  options.out_dir = fuzz::ScratchDir() + "/study";
  options.evaluate.bootstrap_replicates = 0;
  base::StatusOr<pipeline::StudyDataset> sd = pipeline::LoadStudyDataset(input, *dataset, options);
  if (!sd.ok()) {
    FUZZ_CHECK(sd.status().message().find(fuzz::ScratchDir()) != std::string::npos,
               "error names no file: " + sd.status().ToString());
  }
  return 0;
}
