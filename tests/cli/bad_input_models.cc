// bad_input_models OUT_DIR — the network files the CLI bad-input suite needs (tests/cli/bad_input_test.cc), made
// once per build of the suite's fixture: the suite itself links only the io module, and these need LibTorch.
//   estimator.pt             a posewatch-hmr estimator of the smallest valid architecture (untrained; its outputs
//                            do not matter, only that watch and estimate run)
//   segmenter.pt             a built-in segmenter of the smallest valid architecture
//   probe_other_body.pt      a black-box probe recorded as trained on meshes of 100 vertices (another body
//                            model than the built-in one the fixture's data and estimator use)
//   deep_meta_estimator.pt   an archive whose every record has a valid CRC-32 and whose metadata is JSON nested
//                            200 000 levels deep (what crashed the loaders' dump())
// Exit 0 with the files written, 1 naming the failure.
#include <torch/torch.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "posewatch/body/body_model.h"
#include "posewatch/learn/hmr_estimator.h"
#include "posewatch/learn/probe_model.h"
#include "posewatch/learn/segmenter_model.h"

using namespace posewatch;

namespace {

int Fail(const std::string& what) {
  std::fprintf(stderr, "bad_input_models: %s\n", what.c_str());
  return 1;
}

int Write(const std::string& out) {
  std::filesystem::create_directories(out);
  learn::HmrModelInfo info;
  info.architecture.base_width = 8;
  info.architecture.input_size = 32;
  info.architecture.regressor_hidden = 8;
  info.architecture.iterations = 1;
  info.body_model = "builtin";
  auto builtin = std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const body::BodyModel*) {});
  auto est = learn::HmrEstimator::Create(info, builtin, 4);
  if (!est.ok()) return Fail(est.status().ToString());
  if (base::Status s = (*est)->Save(out + "/estimator.pt"); !s.ok()) return Fail(s.ToString());

  learn::SegmenterArchitecture arch;
  arch.input_size = 32;
  arch.base_width = 4;
  auto seg = learn::SegmenterModel::Create(arch, 2);
  if (!seg.ok()) return Fail(seg.status().ToString());
  if (base::Status s = seg->Save(out + "/segmenter.pt"); !s.ok()) return Fail(s.ToString());

  learn::ProbeModelInfo pinfo;
  pinfo.architecture.inputs = learn::ProbeInputs::kOutputs;
  pinfo.architecture.motion = false;
  pinfo.architecture.hidden = {4};
  const int d = pinfo.architecture.input_size();
  pinfo.input_mean.assign(static_cast<size_t>(d), 0.f);
  pinfo.input_std.assign(static_cast<size_t>(d), 1.f);
  pinfo.body_model = "other.npz";
  pinfo.body_model_vertices = 100;
  auto probe = learn::ProbeModel::Create(pinfo, 3);
  if (!probe.ok()) return Fail(probe.status().ToString());
  if (base::Status s = probe->Save(out + "/probe_other_body.pt"); !s.ok()) return Fail(s.ToString());

  torch::serialize::OutputArchive ar;
  ar.write("posewatch_hmr_metadata", c10::IValue(std::string(200000, '[') + std::string(200000, ']')));
  ar.save_to(out + "/deep_meta_estimator.pt");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: bad_input_models OUT_DIR\n");
    return 2;
  }
  try {
    return Write(argv[1]);
  } catch (const std::exception& e) {
    return Fail(e.what());
  }
}
