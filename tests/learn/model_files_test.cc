// Truncated and corrupted model and checkpoint files of `learn` (issue 15): each load must answer a Status —
// kDataLoss naming the file for anything that is not a whole archive — and never throw out of the call or crash
// inside LibTorch. The files are real archives written by Save / a cancelled training, then cut or bit-flipped.
// (No libFuzzer harness for these files yet: LibTorch is not instrumented, and a clang build of the learn module
// did not fit the session that wrote this; these cases are the deterministic part of what it would cover.)
#include <gtest/gtest.h>

#include <torch/torch.h>

#include <fstream>
#include <iterator>
#include <string>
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
  HmrModelInfo info;
  info.architecture.base_width = 8;
  info.architecture.input_size = 32;
  info.architecture.regressor_hidden = 32;
  auto builtin =
      std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const body::BodyModel*) {});
  auto est = HmrEstimator::Create(info, builtin, 4);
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

}  // namespace
}  // namespace posewatch::learn
