// fuzz/tiny_dataset.h — a tiny valid dataset on disk for the harnesses that read a file inside a dataset
// (posewatch.json, a predictions folder, a score CSV), and for the seed-corpus generator.
//
// The folder holds body.npz (the 50-vertex model of tests/body/tiny_model.h with an "h36m" regressor),
// dataset.npz (6 samples in 2 sequences: imgname, center, scale, S, seq_id, frame), predictions.npz
// (pred_vertices [6,50,3], pred_camera [6,3], pred_betas [6,2]), losses.csv and scores.csv (valid, with the
// columns `posewatch score` writes).
#pragma once

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "body/tiny_model.h"
#include "posewatch/base/file.h"
#include "posewatch/body/body_model.h"
#include "posewatch/io/csv.h"
#include "posewatch/io/npy.h"

namespace posewatch::fuzz {

inline constexpr int kTinySamples = 6;

inline io::NpzWriter TinyPredictions(int first, int count) {
  const body::BodyModelData d = body::testing::TinyModelData();
  const int64_t v = d.v_template.rows();
  std::vector<float> verts, cams, betas;
  for (int i = first; i < first + count; ++i) {
    for (int64_t r = 0; r < v; ++r) {
      for (int c = 0; c < 3; ++c) verts.push_back(d.v_template(r, c) + 0.001f * static_cast<float>(i));
    }
    cams.insert(cams.end(), {0.9f + 0.01f * static_cast<float>(i), 0.01f, -0.02f});
    betas.insert(betas.end(), {0.1f * static_cast<float>(i), -0.2f});
  }
  io::NpzWriter w;
  w.Add("pred_vertices", io::NpyArray::FromFloat32({count, v, 3}, verts.data()));
  w.Add("pred_camera", io::NpyArray::FromFloat32({count, 3}, cams.data()));
  w.Add("pred_betas", io::NpyArray::FromFloat32({count, 2}, betas.data()));
  return w;
}

inline std::string TinyScoresCsv() {
  io::CsvTable t({"index", "feature_badness", "feature_valid", "feature_ms", "feature_pred_mask_iou",
                  "feature_pred_mpjpe_mm", "feature_pred_rec_mm", "feature_pred_shape_mm", "time_badness", "time_valid"});
  for (int i = 0; i < kTinySamples; ++i) {
    (void)t.AddRowDoubles({double(i), 0.1 * i, 1, 0.5, NAN, 40.0 + i, NAN, NAN, i == 0 ? NAN : 0.3 * i, i == 0 ? 0.0 : 1.0});
  }
  return io::SerializeCsv(t);
}

inline std::string TinyLossesCsv() {
  io::CsvTable t({"index", "mask_iou", "mpjpe_mm", "rec_mm", "shape_mm"});
  for (int i = 0; i < kTinySamples; ++i) (void)t.AddRowDoubles({double(i), 0.9 - 0.1 * i, 30.0 + 7 * i, 20.0 + 3 * i, NAN});
  return io::SerializeCsv(t);
}

/// Writes the tiny dataset into `dir` (which must exist). Throws on failure (a harness set-up bug).
inline void WriteTinyDataset(const std::string& dir) {
  body::BodyModelData d = body::testing::TinyModelData();
  geometry::MatrixXfR h36m = geometry::MatrixXfR::Zero(17, d.v_template.rows());
  for (int j = 0; j < 17; ++j) h36m(j, j) = 1.f;
  d.regressors["h36m"] = h36m;
  auto model = body::BodyModel::FromData(d);
  if (!model.ok() || !model->SaveNpz(dir + "/body.npz").ok()) throw std::runtime_error("tiny body model");
  std::vector<std::string> names;
  std::vector<double> center, scale;
  std::vector<float> s(kTinySamples * 24 * 4, 0.f);
  std::vector<int64_t> seq, frame;
  for (int i = 0; i < kTinySamples; ++i) {
    names.push_back("img_" + std::to_string(i) + ".png");
    center.insert(center.end(), {100.0 + i, 80.0});
    scale.push_back(1.1);
    for (int j = 0; j < 24; ++j) {
      s[static_cast<size_t>((i * 24 + j) * 4 + 0)] = 0.01f * static_cast<float>(j);
      s[static_cast<size_t>((i * 24 + j) * 4 + 3)] = 1.f;
    }
    seq.push_back(i / 3);
    frame.push_back(i % 3);
  }
  io::NpzWriter ds;
  ds.Add("imgname", io::NpyArray::FromStrings(names));
  ds.Add("center", io::NpyArray::FromFloat64({kTinySamples, 2}, center.data()));
  ds.Add("scale", io::NpyArray::FromFloat64({kTinySamples}, scale.data()));
  ds.Add("S", io::NpyArray::FromFloat32({kTinySamples, 24, 4}, s.data()));
  ds.Add("seq_id", io::NpyArray::FromInt64({kTinySamples}, seq.data()));
  ds.Add("frame", io::NpyArray::FromInt64({kTinySamples}, frame.data()));
  if (!ds.Write(dir + "/dataset.npz").ok()) throw std::runtime_error("tiny dataset.npz");
  if (!TinyPredictions(0, kTinySamples).Write(dir + "/predictions.npz").ok()) {
    throw std::runtime_error("tiny predictions.npz");
  }
  if (!base::WriteFileAtomically(dir + "/scores.csv", TinyScoresCsv()).ok() ||
      !base::WriteFileAtomically(dir + "/losses.csv", TinyLossesCsv()).ok()) {
    throw std::runtime_error("tiny CSVs");
  }
}

}  // namespace posewatch::fuzz
