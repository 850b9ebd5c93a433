// BodyModel <-> SMPL-layout .npz (conventions §4), and extra regressors from .npy files.
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "posewatch/body/body_model.h"
#include "posewatch/io/npy.h"

namespace posewatch::body {
namespace {

constexpr int64_t kRootSentinelU32 = 4294967295LL;
const char kRegressorPrefix[] = "J_regressor_";

std::string KeyContext(const std::string& path, const std::string& key) { return path + ": key '" + key + "'"; }

// Reads a numeric member, checks its shape (-1 = any) and converts it to float32.
base::StatusOr<io::Array<float>> ReadFloat(const io::NpzReader& npz, const std::string& key,
                                           const std::vector<int64_t>& expected) {
  POSEWATCH_ASSIGN_OR_RETURN(io::NpyArray a, npz.Read(key));
  const std::string context = KeyContext(npz.path(), key);
  if (!io::IsNumeric(a.dtype())) {
    return base::InvalidArgumentError(context + ": expected a numeric (float) array, found dtype " +
                                      std::string(io::ToString(a.dtype())));
  }
  POSEWATCH_RETURN_IF_ERROR(io::CheckShape(a.shape(), expected, context));
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<float> values, a.ToFloat32());
  io::Array<float> out;
  out.shape = a.shape();
  out.data = std::move(values);
  return out;
}

base::StatusOr<io::Array<int64_t>> ReadInt(const io::NpzReader& npz, const std::string& key,
                                           const std::vector<int64_t>& expected) {
  POSEWATCH_ASSIGN_OR_RETURN(io::NpyArray a, npz.Read(key));
  const std::string context = KeyContext(npz.path(), key);
  const io::DType d = a.dtype();
  const bool is_int = d == io::DType::kInt8 || d == io::DType::kUInt8 || d == io::DType::kInt16 ||
                      d == io::DType::kUInt16 || d == io::DType::kInt32 || d == io::DType::kUInt32 ||
                      d == io::DType::kInt64 || d == io::DType::kUInt64;
  if (!is_int) {
    return base::InvalidArgumentError(context + ": expected an integer array, found dtype " +
                                      std::string(io::ToString(d)));
  }
  POSEWATCH_RETURN_IF_ERROR(io::CheckShape(a.shape(), expected, context));
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<int64_t> values, a.ToInt64());
  io::Array<int64_t> out;
  out.shape = a.shape();
  out.data = std::move(values);
  return out;
}

geometry::MatrixXfR ToMatrix(const std::vector<float>& values, int64_t rows, int64_t cols) {
  geometry::MatrixXfR m(rows, cols);
  if (m.size() > 0) std::copy(values.begin(), values.end(), m.data());
  return m;
}

// (V,3,K) C-ordered is exactly the [V*3, K] row-major matrix with row 3*v+c.
geometry::MatrixXfR BlendShapes(const io::Array<float>& a) {
  return ToMatrix(a.data, a.dim(0) * a.dim(1), a.dim(2));
}

std::string BaseName(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

// Steps of BodyModel::LoadNpz.

// kintree_table: row 0 the parents (-1 or its unsigned form for the root), row 1 the joints 0..23 in order.
base::Status ReadKinematicTree(const io::NpzReader& npz, const std::string& path, BodyModelData* d) {
  POSEWATCH_ASSIGN_OR_RETURN(io::Array<int64_t> kt, ReadInt(npz, "kintree_table", {2, 24}));
  for (int k = 0; k < 24; ++k) {
    const int64_t p = kt.data[static_cast<size_t>(k)];
    if (p == -1 || p == kRootSentinelU32) {
      d->parents[static_cast<size_t>(k)] = -1;
    } else if (p < 0 || p >= 24) {
      return base::InvalidArgumentError(KeyContext(path, "kintree_table") + ": expected parent indices in [0,23] or the "
                                        "root sentinel -1 / 4294967295, found " + std::to_string(p) + " for joint " +
                                        std::to_string(k));
    } else {
      d->parents[static_cast<size_t>(k)] = static_cast<int>(p);
    }
    const int64_t id = kt.data[static_cast<size_t>(24 + k)];
    if (id != k) {
      return base::InvalidArgumentError(KeyContext(path, "kintree_table") + ": expected row 1 to list joints 0..23 in "
                                        "order, found " + std::to_string(id) + " at column " + std::to_string(k));
    }
  }
  return base::Status::Ok();
}

// f: [F,3] vertex indices, each in [0, V).
base::Status ReadFaces(const io::NpzReader& npz, const std::string& path, int64_t V, BodyModelData* d) {
  POSEWATCH_ASSIGN_OR_RETURN(io::Array<int64_t> f, ReadInt(npz, "f", {-1, 3}));
  d->faces.resize(f.dim(0), 3);
  for (int64_t i = 0; i < f.size(); ++i) {
    const int64_t idx = f.data[static_cast<size_t>(i)];
    if (idx < 0 || idx >= V) {
      return base::InvalidArgumentError(KeyContext(path, "f") + ": expected vertex indices in [0," + std::to_string(V - 1) +
                                        "], found " + std::to_string(idx) + " in face " + std::to_string(i / 3));
    }
    d->faces.data()[i] = static_cast<int32_t>(idx);
  }
  return base::Status::Ok();
}

// face_parts: one body part a face, each below kNumBodyParts.
base::Status ReadFaceParts(const io::NpzReader& npz, const std::string& path, BodyModelData* d) {
  POSEWATCH_ASSIGN_OR_RETURN(io::Array<int64_t> fp, ReadInt(npz, "face_parts", {d->faces.rows()}));
  d->face_parts.resize(fp.data.size());
  for (size_t i = 0; i < fp.data.size(); ++i) {
    if (fp.data[i] < 0 || fp.data[i] >= kNumBodyParts) {
      return base::InvalidArgumentError(KeyContext(path, "face_parts") + ": expected values in [0," +
                                        std::to_string(kNumBodyParts - 1) + "], found " + std::to_string(fp.data[i]) +
                                        " for face " + std::to_string(i));
    }
    d->face_parts[i] = static_cast<uint8_t>(fp.data[i]);
  }
  return base::Status::Ok();
}

}  // namespace

base::StatusOr<BodyModel> BodyModel::LoadNpz(const std::string& path) {
  POSEWATCH_ASSIGN_OR_RETURN(io::NpzReader npz, io::NpzReader::Open(path));
  BodyModelData d;
  POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> vt, ReadFloat(npz, "v_template", {-1, 3}));
  const int64_t V = vt.dim(0);
  if (V < 1) return base::InvalidArgumentError(KeyContext(path, "v_template") + ": expected at least one vertex, found 0");
  d.v_template.resize(V, 3);
  std::copy(vt.data.begin(), vt.data.end(), d.v_template.data());

  POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> sd, ReadFloat(npz, "shapedirs", {V, 3, -1}));
  d.shapedirs = BlendShapes(sd);
  if (npz.Has("posedirs")) {
    POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> pd, ReadFloat(npz, "posedirs", {V, 3, kNumPoseFeatures}));
    d.posedirs = BlendShapes(pd);
  }
  POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> jr, ReadFloat(npz, "J_regressor", {24, V}));
  d.j_regressor = ToMatrix(jr.data, 24, V);
  POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> w, ReadFloat(npz, "weights", {V, 24}));
  d.weights = ToMatrix(w.data, V, 24);

  POSEWATCH_RETURN_IF_ERROR(ReadKinematicTree(npz, path, &d));
  POSEWATCH_RETURN_IF_ERROR(ReadFaces(npz, path, V, &d));
  for (const std::string& key : npz.keys()) {
    if (key.rfind(kRegressorPrefix, 0) != 0) continue;
    const std::string name = key.substr(sizeof(kRegressorPrefix) - 1);
    if (name.empty()) continue;
    POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> r, ReadFloat(npz, key, {-1, V}));
    d.regressors[name] = ToMatrix(r.data, r.dim(0), V);
  }
  if (npz.Has("face_parts")) POSEWATCH_RETURN_IF_ERROR(ReadFaceParts(npz, path, &d));
  if (npz.Has("shape_component_names")) {
    POSEWATCH_ASSIGN_OR_RETURN(d.shape_component_names,
                               npz.GetStrings("shape_component_names", {d.shapedirs.cols()}));
  }
  if (npz.Has("model_name")) {
    POSEWATCH_ASSIGN_OR_RETURN(std::vector<std::string> names, npz.GetStrings("model_name", {1}));
    d.name = names[0];
  } else {
    d.name = V == 6890 ? "smpl" : BaseName(path);
  }
  base::StatusOr<BodyModel> model = FromData(std::move(d));
  if (!model.ok()) return model.status().WithContext(path);
  return model;
}

base::Status BodyModel::LoadRegressorNpy(const std::string& name, const std::string& path) {
  POSEWATCH_ASSIGN_OR_RETURN(io::NpyArray a, io::ReadNpy(path));
  if (!io::IsNumeric(a.dtype())) {
    return base::InvalidArgumentError(path + ": expected a numeric [J," + std::to_string(num_vertices()) +
                                      "] regressor, found dtype " + std::string(io::ToString(a.dtype())));
  }
  POSEWATCH_RETURN_IF_ERROR(io::CheckShape(a.shape(), {-1, num_vertices()}, path));
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<float> values, a.ToFloat32());
  base::Status s = AddRegressor(name, ToMatrix(values, a.shape()[0], num_vertices()));
  return s.ok() ? s : s.WithContext(path);
}

base::Status BodyModel::SaveNpz(const std::string& path) const {
  const int64_t V = num_vertices();
  const int64_t B = num_betas();
  io::NpzWriter w;
  w.Add("v_template", io::NpyArray::FromFloat32({V, 3}, data_.v_template.data()));
  w.Add("shapedirs", io::NpyArray::FromFloat32({V, 3, B}, data_.shapedirs.data()));
  if (data_.posedirs.size() == 0) {
    const std::vector<float> zeros(static_cast<size_t>(V * 3 * kNumPoseFeatures), 0.f);
    w.Add("posedirs", io::NpyArray::FromFloat32({V, 3, kNumPoseFeatures}, zeros.data()));
  } else {
    w.Add("posedirs", io::NpyArray::FromFloat32({V, 3, kNumPoseFeatures}, data_.posedirs.data()));
  }
  w.Add("J_regressor", io::NpyArray::FromFloat32({24, V}, data_.j_regressor.data()));
  w.Add("weights", io::NpyArray::FromFloat32({V, 24}, data_.weights.data()));
  std::vector<int64_t> kintree(48);
  for (int k = 0; k < 24; ++k) {
    kintree[static_cast<size_t>(k)] = data_.parents[static_cast<size_t>(k)];
    kintree[static_cast<size_t>(24 + k)] = k;
  }
  w.Add("kintree_table", io::NpyArray::FromInt64({2, 24}, kintree.data()));
  w.Add("f", io::NpyArray::FromInt32({data_.faces.rows(), 3}, data_.faces.data()));
  for (const auto& [name, r] : data_.regressors) {
    w.Add(kRegressorPrefix + name, io::NpyArray::FromFloat32({r.rows(), r.cols()}, r.data()));
  }
  if (!data_.face_parts.empty()) {
    w.Add("face_parts", io::NpyArray::FromUInt8({static_cast<int64_t>(data_.face_parts.size())}, data_.face_parts.data()));
  }
  if (!data_.shape_component_names.empty()) {
    w.Add("shape_component_names", io::NpyArray::FromStrings(data_.shape_component_names, /*unicode=*/true));
  }
  w.Add("model_name", io::NpyArray::FromStrings({data_.name}, /*unicode=*/true));
  return w.Write(path, /*compressed=*/true);
}

}  // namespace posewatch::body
