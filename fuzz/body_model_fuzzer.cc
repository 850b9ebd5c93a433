// Fuzzes the SMPL-layout body-model loader (BodyModel::LoadNpz) on whole .npz files.
// Properties: no crash, no exception; a model that loads saves (SaveNpz) and loads back with the same sizes and
// arrays (the loader validates everything the forward pass relies on, so a forward pass at the zero pose of a
// loaded model must also run).
#include <cstdint>
#include <cstring>
#include <string>

#include "fuzz_util.h"
#include "posewatch/body/body_model.h"

using namespace posewatch;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      fuzz::WriteScratch("model.npz", std::string_view(reinterpret_cast<const char*>(data), size));
  base::StatusOr<body::BodyModel> model = body::BodyModel::LoadNpz(path);
  if (!model.ok()) return 0;
  const std::string saved = fuzz::ScratchDir() + "/saved.npz";
  const base::Status s = model->SaveNpz(saved);
  FUZZ_CHECK(s.ok(), s.ToString());
  base::StatusOr<body::BodyModel> back = body::BodyModel::LoadNpz(saved);
  FUZZ_CHECK(back.ok(), back.status().ToString());
  FUZZ_CHECK(back->num_vertices() == model->num_vertices() && back->num_betas() == model->num_betas(),
             "sizes changed in save -> load");
  const auto same = [](const auto& a, const auto& b) {  // bitwise, so that NaN == NaN
    return a.size() == b.size() &&
           std::memcmp(a.data(), b.data(), sizeof(*a.data()) * static_cast<size_t>(a.size())) == 0;
  };
  FUZZ_CHECK(same(back->data().v_template, model->data().v_template), "v_template changed in save -> load");
  FUZZ_CHECK(same(back->data().weights, model->data().weights), "weights changed in save -> load");
  FUZZ_CHECK(same(back->data().shapedirs, model->data().shapedirs), "shapedirs changed in save -> load");
  body::RotationSet identity;
  for (auto& r : identity) r.setIdentity();
  body::BodyOutput out;
  const base::Status f = model->Forward(identity, nullptr, 0, &out);
  FUZZ_CHECK(f.ok(), "forward pass of a loaded model: " + f.ToString());
  FUZZ_CHECK(out.vertices.rows() == model->num_vertices(), "forward pass gave the wrong vertex count");
  return 0;
}
