// Fuzzes the predictions-folder reader: the input is split (at "\n--8<--\n") into up to three batch files
// batch_1.npz, batch_2.npz, batch_10.npz of a folder, read against the tiny 6-sample dataset; then every
// prediction is fetched (batches are read lazily, through the cache), twice.
// Properties: no crash, no exception; Open either fails with a Status or gives a dataset whose predictions are
// each a Status or a mesh of the model's vertex count; the two passes agree (the batch cache is consistent).
#include <cstdint>
#include <cstring>
#include <filesystem>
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
  const std::string folder = fuzz::ScratchDir() + "/preds";
  std::filesystem::remove_all(folder);
  std::filesystem::create_directories(folder);
  const char* names[] = {"batch_1.npz", "batch_2.npz", "batch_10.npz"};
  const auto parts = fuzz::SplitParts(std::string_view(reinterpret_cast<const char*>(data), size), 3);
  for (size_t k = 0; k < parts.size(); ++k) fuzz::WriteScratch(std::string("preds/") + names[k], parts[k]);

  data::DatasetSpec spec;
  spec.name = "fuzz";
  spec.dataset_npz = fuzz::ScratchDir() + "/dataset.npz";
  spec.predictions = folder;
  spec.body_model = fuzz::ScratchDir() + "/body.npz";
  base::StatusOr<data::Dataset> ds = data::Dataset::Open(spec);
  if (!ds.ok()) return 0;
  std::vector<base::StatusCode> codes;
  for (int64_t i = 0; i < ds->size(); ++i) {
    base::StatusOr<data::Prediction> p = ds->prediction(i);
    codes.push_back(p.status().code());
    if (p.ok()) {
      FUZZ_CHECK(p->vertices.rows() == ds->body_model().num_vertices(), "prediction with the wrong vertex count");
    }
  }
  for (int64_t i = ds->size() - 1; i >= 0; --i) {
    FUZZ_CHECK(ds->prediction(i).status().code() == codes[static_cast<size_t>(i)], "second pass disagrees");
  }
  return 0;
}
