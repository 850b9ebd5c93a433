// Truncated and corrupted model and checkpoint files of `learn`: each load must answer a Status —
// kDataLoss naming the file for anything that is not a whole archive — and never throw out of the call or crash
// inside LibTorch. The files are real archives written by Save / a cancelled training, then cut or bit-flipped.
// fuzz/learn_models_fuzzer.cc fuzzes the same loaders; these cases are its deterministic part, and the
// MetadataField... / StateField... cases hold the bugs found while writing it.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include <fstream>
#include <iterator>
#include <string>
#include <utility>
#include <vector>

#include "learn/toy_examples.h"
#include "posewatch/base/file.h"
#include "posewatch/body/body_model.h"
#include "posewatch/learn/atom_model.h"
#include "posewatch/learn/atom_train_loop.h"
#include "posewatch/learn/atom_train_options.h"
#include "posewatch/learn/hmr_estimator.h"
#include "posewatch/learn/segmenter_model.h"
#include "posewatch/learn/segmenter_training.h"
#include "scoped_dir.h"

namespace posewatch::learn {
namespace {

using base::StatusCode;
using testing::ScopedDir;

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// Cut points: the empty file, a few bytes, inside the first record, halfway, inside the zip central directory,
// one byte short.
std::vector<size_t> CutPoints(size_t size) {
  return {0, 1, 4, 30, 100, size / 4, size / 2, size - 200, size - 22, size - 1};
}

// Byte offsets to flip: 48 spread evenly over the file (records, their local headers, the central directory).
std::vector<size_t> FlipPoints(size_t size) {
  std::vector<size_t> out;
  for (size_t k = 0; k < 48; ++k) out.push_back(k * (size - 1) / 47);
  return out;
}

// Loads every cut and every flipped variant of `whole` with `load`, which returns the load's Status. A cut
// file must be kDataLoss with the path in the message; a flipped byte may go unnoticed (a weight's bits), but
// then the load succeeds — it must not be any other code, nor throw.
template <typename Load>
void CheckCutsAndFlips(const ScopedDir& dir, const std::string& whole, const std::string& name, Load load) {
  ASSERT_GT(whole.size(), 1000u) << name;
  const std::string path = dir.file("cut_" + name);
  for (size_t cut : CutPoints(whole.size())) {
    WriteBytes(path, whole.substr(0, cut));
    base::Status s;
    ASSERT_NO_THROW(s = load(path)) << name << " cut at " << cut;
    EXPECT_EQ(s.code(), StatusCode::kDataLoss) << name << " cut at " << cut << " of " << whole.size() << ": "
                                               << s.ToString();
    EXPECT_NE(s.message().find(path), std::string::npos) << s.ToString();
  }
  for (size_t at : FlipPoints(whole.size())) {
    std::string bytes = whole;
    bytes[at] = static_cast<char>(bytes[at] ^ 0xFF);
    WriteBytes(path, bytes);
    base::Status s;
    ASSERT_NO_THROW(s = load(path)) << name << " flipped at " << at;
    EXPECT_TRUE(s.ok() || s.code() == StatusCode::kDataLoss)
        << name << " flipped at " << at << " of " << whole.size() << ": " << s.ToString();
  }
}

AtomArchitecture TinyAtom() {
  AtomArchitecture a;
  a.input_size = 32;
  a.base_width = 8;
  return a;
}

// A narrow posewatch-hmr (base width 8, 32 px, regressor 32) on the built-in body model.
base::StatusOr<std::unique_ptr<HmrEstimator>> TinyHmr() {
  HmrModelInfo info;
  info.architecture.base_width = 8;
  info.architecture.input_size = 32;
  info.architecture.regressor_hidden = 32;
  auto builtin =
      std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const body::BodyModel*) {});
  return HmrEstimator::Create(info, builtin, 4);
}

TEST(AtomModelFile, TruncatedOrCorruptIsDataLossNeverACrash) {
  ScopedDir dir("model_files");
  auto model = AtomModel::Create(TinyAtom(), 3);
  ASSERT_TRUE(model.ok());
  ASSERT_TRUE(model->Save(dir.file("atom.pt")).ok());
  CheckCutsAndFlips(dir, ReadBytes(dir.file("atom.pt")), "atom.pt",
                    [](const std::string& p) { return AtomModel::Load(p).status(); });
}

TEST(HmrEstimatorFile, TruncatedOrCorruptIsDataLossNeverACrash) {
  ScopedDir dir("model_files");
  auto est = TinyHmr();
  ASSERT_TRUE(est.ok()) << est.status().ToString();
  ASSERT_TRUE((*est)->Save(dir.file("hmr.pt")).ok());
  CheckCutsAndFlips(dir, ReadBytes(dir.file("hmr.pt")), "hmr.pt",
                    [](const std::string& p) { return HmrEstimator::Load(p).status(); });
}

AtomTrainOptions SmallTraining(const std::string& checkpoint) {
  AtomTrainOptions o;
  o.architecture = TinyAtom();
  o.architecture.head_hidden = {16};
  o.epochs = 2;
  o.batch_size = 8;
  o.early_stopping_patience = 0;
  o.selection_start_fraction = 0.0;
  o.seed = 5;
  o.image_augmentation.probability = 0.0;
  o.checkpoint_path = checkpoint;
  return o;
}

TEST(AtomCheckpointFile, ResumeFromATruncatedOrCorruptCheckpointIsDataLossNeverACrash) {
  ScopedDir dir("model_files");
  const std::string ckpt = dir.file("run.ckpt");
  testing::ToyExampleSource train(16, 32, 2, 0), val(8, 32, 2, 1000);
  // A real checkpoint: a run cancelled after its first step saves one.
  AtomTrainOptions first = SmallTraining(ckpt);
  int steps = 0;
  first.progress = [&](const base::ProgressUpdate& u) {
    return u.stage.find("validated") != std::string::npos || ++steps < 3;
  };
  auto model = AtomModel::Create(first.architecture, first.seed);
  ASSERT_TRUE(model.ok());
  ASSERT_EQ(TrainOnExamples(train, val, first, &*model).status().code(), StatusCode::kCancelled);
  const std::string whole = ReadBytes(ckpt);
  AtomTrainOptions resume = SmallTraining(dir.file("cut_run.ckpt"));
  resume.resume = true;
  resume.remove_checkpoint_when_done = false;
  const auto load = [&](const std::string& p) {
    AtomTrainOptions o = resume;
    o.checkpoint_path = p;
    auto m = AtomModel::Create(o.architecture, o.seed);
    if (!m.ok()) return m.status();
    return TrainOnExamples(train, val, o, &*m).status();
  };
  // Cuts only: LibTorch does not check the records' CRCs, so a flipped byte in a tensor goes unnoticed and the
  // resumed run trains on (its result is a training question, not a loading one).
  const std::string path = dir.file("cut_run.ckpt");
  for (size_t cut : CutPoints(whole.size())) {
    WriteBytes(path, whole.substr(0, cut));
    base::Status s;
    ASSERT_NO_THROW(s = load(path)) << "cut at " << cut;
    EXPECT_EQ(s.code(), StatusCode::kDataLoss) << "cut at " << cut << " of " << whole.size() << ": " << s.ToString();
    EXPECT_NE(s.message().find(path), std::string::npos) << s.ToString();
  }
}

// A checkpoint archive whose state names the right format but lacks the fingerprint (or has fields of the
// wrong type) is corrupt: kDataLoss, not the trainer's catch-all error.
TEST(AtomCheckpointFile, StateWithoutFingerprintIsDataLoss) {
  ScopedDir dir("model_files");
  const std::string ckpt = dir.file("nofp.ckpt");
  torch::serialize::OutputArchive ar;
  ar.write("state", c10::IValue(std::string("{\"format\": \"posewatch-atom-checkpoint\"}")));
  ar.save_to(ckpt);
  AtomTrainOptions o = SmallTraining(ckpt);
  o.resume = true;
  o.remove_checkpoint_when_done = false;
  testing::ToyExampleSource train(16, 32, 2, 0), val(8, 32, 2, 1000);
  auto model = AtomModel::Create(o.architecture, o.seed);
  ASSERT_TRUE(model.ok());
  const base::Status s = TrainOnExamples(train, val, o, &*model).status();
  EXPECT_EQ(s.code(), StatusCode::kDataLoss) << s.ToString();
  EXPECT_NE(s.message().find("fingerprint"), std::string::npos) << s.ToString();
}

TEST(SegmenterFile, TruncatedOrCorruptIsDataLossNeverACrash) {
  ScopedDir dir("model_files");
  SegmenterArchitecture arch;
  arch.input_size = 32;
  arch.base_width = 4;
  auto seg = SegmenterModel::Create(arch, 2);
  ASSERT_TRUE(seg.ok()) << seg.status().ToString();
  ASSERT_TRUE(seg->Save(dir.file("seg.pt")).ok());
  CheckCutsAndFlips(dir, ReadBytes(dir.file("seg.pt")), "seg.pt",
                    [](const std::string& p) { return SegmenterModel::Load(p).status(); });
}

// Metadata JSON of the right shape with a field of the wrong type or an out-of-range number (found reading the
// loaders for the learn_models fuzz harness and reproduced with it): `"format": 5` made nlohmann's
// value() throw type_error out of the loaders, and a float such as 1e300 in an integer field was converted with
// an undefined cast. Each must be kDataLoss naming the file.
void WriteMetadataOnly(const std::string& path, const char* key, const std::string& json_text) {
  torch::serialize::OutputArchive ar;
  ar.write(key, c10::IValue(json_text));
  ar.save_to(path);
}

// The variants of a model's metadata `meta` that the loaders must refuse as kDataLoss.
std::vector<std::pair<std::string, std::string>> BadMetadata(const std::string& meta, bool has_version) {
  const nlohmann::json good = nlohmann::json::parse(meta);
  std::vector<std::pair<std::string, std::string>> out;
  auto with = [&](const std::string& what, auto edit) {
    nlohmann::json j = good;
    edit(j);
    out.emplace_back(what, j.dump());
  };
  with("format a number", [](nlohmann::json& j) { j["format"] = 5; });
  with("format an array", [](nlohmann::json& j) { j["format"] = {1, 2}; });
  if (has_version) with("version a string", [](nlohmann::json& j) { j["version"] = "1"; });
  if (has_version) with("version 1e300", [](nlohmann::json& j) { j["version"] = 1e300; });
  with("input_size 1e300", [](nlohmann::json& j) { j["architecture"]["input_size"] = 1e300; });
  with("input_size -1e300", [](nlohmann::json& j) { j["architecture"]["input_size"] = -1e300; });
  with("base_width 2^32 + 8", [](nlohmann::json& j) { j["architecture"]["base_width"] = 4294967304ULL; });
  with("base_width 8.5", [](nlohmann::json& j) { j["architecture"]["base_width"] = 8.5; });
  // Found by learn_metadata: a name the file should not hold was kInvalidArgument, as if the caller had erred.
  with("backbone 'resnet36'", [](nlohmann::json& j) { j["architecture"]["backbone"] = "resnet36"; });
  // Altered JSON inside an archive whose checksums are valid: nesting that would overflow the stack in the first
  // dump() or copy (training_options is dumped back into the loaded info), and a megabyte value the message
  // must not quote whole.
  nlohmann::json placeholder = good;
  placeholder["training_options"] = "@DEEP@";
  std::string deep = placeholder.dump();
  deep.replace(deep.find("\"@DEEP@\""), 8, std::string(200000, '[') + std::string(200000, ']'));
  out.emplace_back("training_options nested 200000 deep", deep);
  with("format a 1 MiB string", [](nlohmann::json& j) { j["format"] = std::string(1 << 20, 'f'); });
  return out;
}

template <typename Load>
void CheckBadMetadata(const ScopedDir& dir, const char* key, const std::string& meta, bool has_version, Load load) {
  const std::string path = dir.file("bad_meta.pt");
  for (const auto& [what, text] : BadMetadata(meta, has_version)) {
    WriteMetadataOnly(path, key, text);
    base::Status s;
    ASSERT_NO_THROW(s = load(path)) << what;
    EXPECT_EQ(s.code(), StatusCode::kDataLoss) << what << ": " << s.ToString();
    EXPECT_NE(s.message().find(path), std::string::npos) << what << ": " << s.ToString();
    EXPECT_LT(s.message().size(), 4096u) << what;
  }
}

TEST(AtomModelFile, MetadataFieldOfTheWrongTypeOrRangeIsDataLossNotAnException) {
  ScopedDir dir("model_files");
  auto model = AtomModel::Create(TinyAtom(), 3);
  ASSERT_TRUE(model.ok());
  CheckBadMetadata(dir, "posewatch_metadata", model->info().ToJson(), /*has_version=*/true,
                   [](const std::string& p) { return AtomModel::Load(p).status(); });
}

TEST(HmrEstimatorFile, MetadataFieldOfTheWrongTypeOrRangeIsDataLossNotAnException) {
  ScopedDir dir("model_files");
  auto est = TinyHmr();
  ASSERT_TRUE(est.ok()) << est.status().ToString();
  CheckBadMetadata(dir, "posewatch_hmr_metadata", (*est)->info().ToJson(), /*has_version=*/false,
                   [](const std::string& p) { return HmrEstimator::Load(p).status(); });
}

TEST(SegmenterFile, MetadataFieldOfTheWrongTypeOrRangeIsDataLossNotAnException) {
  ScopedDir dir("model_files");
  SegmenterArchitecture arch;
  arch.input_size = 32;
  arch.base_width = 4;
  auto seg = SegmenterModel::Create(arch, 2);
  ASSERT_TRUE(seg.ok()) << seg.status().ToString();
  CheckBadMetadata(dir, "posewatch_segmenter_metadata", seg->info().ToJson(), /*has_version=*/true,
                   [](const std::string& p) { return SegmenterModel::Load(p).status(); });
}

// What a trainer on a split too small to hold out a sequence used to write: a held-out IoU of NaN, stored as
// null. The loader refuses it naming the field (and train-segmenter now refuses such a split before training).
TEST(SegmenterFile, HeldOutIouThatIsNoNumberIsDataLossNamingTheField) {
  ScopedDir dir("model_files");
  SegmenterArchitecture arch;
  arch.input_size = 32;
  arch.base_width = 4;
  auto seg = SegmenterModel::Create(arch, 2);
  ASSERT_TRUE(seg.ok()) << seg.status().ToString();
  nlohmann::json meta = nlohmann::json::parse(seg->info().ToJson());
  meta["heldout_iou"] = {{"studio", nullptr}};
  WriteMetadataOnly(dir.file("null_iou.pt"), "posewatch_segmenter_metadata", meta.dump());
  const base::Status s = SegmenterModel::Load(dir.file("null_iou.pt")).status();
  EXPECT_EQ(s.code(), StatusCode::kDataLoss) << s.ToString();
  EXPECT_NE(s.message().find("heldout_iou.studio"), std::string::npos) << s.ToString();
}

// A checkpoint whose state has a format of another type (a best-tensor count of 1e300, the other case, needs a
// whole checkpoint: fuzz/corpus/learn_models/ckpt_best_tensors_1e300 holds it).
TEST(AtomCheckpointFile, StateFieldOfTheWrongTypeOrRangeIsDataLoss) {
  ScopedDir dir("model_files");
  testing::ToyExampleSource train(16, 32, 2, 0), val(8, 32, 2, 1000);
  const std::string deep = "{\"format\": " + std::string(200000, '[') + std::string(200000, ']') + "}";
  for (const std::string& state : {std::string("{\"format\": 5}"), std::string("{\"format\": [\"x\"]}"), deep}) {
    const std::string ckpt = dir.file("bad_state.ckpt");
    torch::serialize::OutputArchive ar;
    ar.write("state", c10::IValue(state));
    ar.save_to(ckpt);
    AtomTrainOptions o = SmallTraining(ckpt);
    o.resume = true;
    o.remove_checkpoint_when_done = false;
    auto model = AtomModel::Create(o.architecture, o.seed);
    ASSERT_TRUE(model.ok());
    base::Status s;
    ASSERT_NO_THROW(s = TrainOnExamples(train, val, o, &*model).status()) << state.substr(0, 40);
    EXPECT_EQ(s.code(), StatusCode::kDataLoss) << state.substr(0, 40) << ": " << s.ToString();
    EXPECT_LT(s.message().size(), 4096u);
    EXPECT_NE(s.message().find(ckpt), std::string::npos) << s.ToString();
  }
}

}  // namespace
}  // namespace posewatch::learn
