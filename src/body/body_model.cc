// BodyModel: validation, precomputation and the linear-blend-skinning forward pass (conventions §4).
#include "posewatch/body/body_model.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "posewatch/body/builtin_model.h"

namespace posewatch::body {
namespace {

constexpr std::array<const char*, kNumBodyParts> kBodyPartNames = {"head",     "torso",    "left_arm",
                                                                   "right_arm", "left_leg", "right_leg"};

std::string Shape2(int64_t rows, int64_t cols) {
  std::ostringstream s;
  s << "[" << rows << "," << cols << "]";
  return s.str();
}

template <typename M>
base::Status CheckMatrix(const M& m, int64_t rows, int64_t cols, const std::string& field) {
  if (m.rows() != rows || m.cols() != cols) {
    return base::InvalidArgumentError("body model field '" + field + "': expected shape " + Shape2(rows, cols) +
                                      ", found " + Shape2(m.rows(), m.cols()));
  }
  for (int64_t i = 0; i < m.size(); ++i) {
    if (!std::isfinite(static_cast<double>(m.data()[i]))) {
      return base::InvalidArgumentError("body model field '" + field + "': expected finite values, found " +
                                        std::to_string(m.data()[i]) + " at flat index " + std::to_string(i));
    }
  }
  return base::Status::Ok();
}

}  // namespace

std::string_view ToString(BodyPart part) {
  const auto i = static_cast<size_t>(part);
  return i < kBodyPartNames.size() ? kBodyPartNames[i] : "unknown";
}

base::StatusOr<BodyPart> BodyPartFromString(std::string_view name) {
  for (size_t i = 0; i < kBodyPartNames.size(); ++i) {
    if (name == kBodyPartNames[i]) return static_cast<BodyPart>(i);
  }
  return base::InvalidArgumentError("unknown body part '" + std::string(name) +
                                    "'; expected one of head, torso, left_arm, right_arm, left_leg, right_leg");
}

base::StatusOr<BodyModel> BodyModel::FromData(BodyModelData data) {
  const int64_t V = data.v_template.rows();
  if (V < 1) return base::InvalidArgumentError("body model field 'v_template': expected [V,3] with V >= 1, found V = 0");
  POSEWATCH_RETURN_IF_ERROR(CheckMatrix(data.v_template, V, 3, "v_template"));
  const int64_t B = data.shapedirs.cols();
  if (data.shapedirs.size() == 0 && data.shapedirs.rows() == 0) {
    data.shapedirs.resize(3 * V, 0);
  }
  POSEWATCH_RETURN_IF_ERROR(CheckMatrix(data.shapedirs, 3 * V, B, "shapedirs"));
  if (data.posedirs.size() == 0) {
    data.posedirs.resize(0, 0);
  } else {
    POSEWATCH_RETURN_IF_ERROR(CheckMatrix(data.posedirs, 3 * V, kNumPoseFeatures, "posedirs"));
  }
  POSEWATCH_RETURN_IF_ERROR(CheckMatrix(data.j_regressor, 24, V, "J_regressor"));
  POSEWATCH_RETURN_IF_ERROR(CheckMatrix(data.weights, V, 24, "weights"));
  for (int64_t v = 0; v < V; ++v) {
    const double sum = data.weights.row(v).cast<double>().sum();
    if (std::abs(sum - 1.0) > 1e-3) {
      return base::InvalidArgumentError("body model field 'weights': expected every row to sum to 1 (within 1e-3), "
                                        "found " + std::to_string(sum) + " in row " + std::to_string(v));
    }
  }
  if (data.parents[0] != -1) {
    return base::InvalidArgumentError("body model field 'kintree_table': expected the root (joint 0) parent -1 or "
                                      "4294967295, found " + std::to_string(data.parents[0]));
  }
  for (int k = 1; k < 24; ++k) {
    const int p = data.parents[static_cast<size_t>(k)];
    if (p < 0 || p >= k) {
      return base::InvalidArgumentError("body model field 'kintree_table': expected the parent of joint " +
                                        std::to_string(k) + " in [0," + std::to_string(k - 1) +
                                        "] (parents precede children), found " + std::to_string(p));
    }
  }
  if (data.faces.rows() < 1) return base::InvalidArgumentError("body model field 'f': expected [F,3] with F >= 1, found F = 0");
  for (int64_t f = 0; f < data.faces.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      if (data.faces(f, c) < 0 || data.faces(f, c) >= V) {
        return base::InvalidArgumentError("body model field 'f': expected vertex indices in [0," + std::to_string(V - 1) +
                                          "], found " + std::to_string(data.faces(f, c)) + " in face " +
                                          std::to_string(f));
      }
    }
  }
  for (const auto& [name, r] : data.regressors) {
    if (name.empty()) return base::InvalidArgumentError("body model field 'regressors': expected non-empty names, found ''");
    if (r.rows() < 1) {
      return base::InvalidArgumentError("body model field 'J_regressor_" + name + "': expected [J," + std::to_string(V) +
                                        "] with J >= 1, found " + Shape2(r.rows(), r.cols()));
    }
    POSEWATCH_RETURN_IF_ERROR(CheckMatrix(r, r.rows(), V, "J_regressor_" + name));
  }
  if (!data.face_parts.empty()) {
    if (static_cast<int64_t>(data.face_parts.size()) != data.faces.rows()) {
      return base::InvalidArgumentError("body model field 'face_parts': expected " + std::to_string(data.faces.rows()) +
                                        " entries (one per face), found " + std::to_string(data.face_parts.size()));
    }
    for (size_t f = 0; f < data.face_parts.size(); ++f) {
      if (data.face_parts[f] >= kNumBodyParts) {
        return base::InvalidArgumentError("body model field 'face_parts': expected values in [0," +
                                          std::to_string(kNumBodyParts - 1) + "], found " +
                                          std::to_string(data.face_parts[f]) + " for face " + std::to_string(f));
      }
    }
  }
  if (!data.shape_component_names.empty() && static_cast<int64_t>(data.shape_component_names.size()) != B) {
    return base::InvalidArgumentError("body model field 'shape_component_names': expected " + std::to_string(B) +
                                      " names (one per beta), found " +
                                      std::to_string(data.shape_component_names.size()));
  }
  BodyModel model;
  model.data_ = std::move(data);
  model.Precompute();
  return model;
}

void BodyModel::Precompute() {
  const int64_t V = num_vertices();
  const int64_t B = num_betas();
  posedirs_zero_ = data_.posedirs.size() == 0 ||
                   std::all_of(data_.posedirs.data(), data_.posedirs.data() + data_.posedirs.size(),
                               [](float x) { return x == 0.f; });
  // Skinning weights as sparse rows: only exact zeros are dropped, so the result is the dense sum.
  skin_.offsets.assign(1, 0);
  skin_.cols.clear();
  skin_.values.clear();
  for (int64_t v = 0; v < V; ++v) {
    for (int k = 0; k < 24; ++k) {
      const float w = data_.weights(v, k);
      if (w != 0.f) {
        skin_.cols.push_back(k);
        skin_.values.push_back(w);
      }
    }
    skin_.offsets.push_back(static_cast<int32_t>(skin_.cols.size()));
  }
  regressor_rows_.clear();
  for (const auto& [name, r] : data_.regressors) regressor_rows_[name] = MakeSparseRows(r);
  // Joints of the shaped template are linear in beta: J = J_reg v_template + (J_reg shapedirs) beta.
  // Accumulated in double so that the float result is the correctly rounded product.
  Eigen::Matrix<double, 72, 1> jt = Eigen::Matrix<double, 72, 1>::Zero();
  Eigen::MatrixXd js = Eigen::MatrixXd::Zero(72, B);
  for (int j = 0; j < 24; ++j) {
    for (int64_t v = 0; v < V; ++v) {
      const double w = data_.j_regressor(j, v);
      if (w == 0.0) continue;
      for (int c = 0; c < 3; ++c) {
        jt(3 * j + c) += w * data_.v_template(v, c);
        if (B > 0) js.row(3 * j + c) += w * data_.shapedirs.row(3 * v + c).cast<double>();
      }
    }
  }
  j_template_ = jt.cast<float>();
  j_shapedirs_ = js.cast<float>();
}

BodyModel::SparseRows BodyModel::MakeSparseRows(const geometry::MatrixXfR& m) {
  SparseRows s;
  s.offsets.assign(1, 0);
  for (int64_t r = 0; r < m.rows(); ++r) {
    for (int64_t c = 0; c < m.cols(); ++c) {
      if (m(r, c) != 0.f) {
        s.cols.push_back(static_cast<int32_t>(c));
        s.values.push_back(m(r, c));
      }
    }
    s.offsets.push_back(static_cast<int32_t>(s.cols.size()));
  }
  return s;
}

const BodyModel& BodyModel::Builtin() {
  static const BodyModel* const model = [] {
    base::StatusOr<BodyModelData> data = GenerateBuiltinModelData(BuiltinModelOptions{});
    if (!data.ok()) throw std::logic_error("posewatch-body generator failed: " + data.status().ToString());
    base::StatusOr<BodyModel> m = FromData(std::move(data).value());
    if (!m.ok()) throw std::logic_error("posewatch-body generator made an invalid model: " + m.status().ToString());
    return new BodyModel(std::move(m).value());
  }();
  return *model;
}

bool BodyModel::IsBuiltinName(const std::string& name) { return name == "builtin" || name == kBuiltinModelName; }

base::StatusOr<BodyModel> BodyModel::Load(const std::string& path_or_builtin) {
  if (IsBuiltinName(path_or_builtin)) return Builtin();
  return LoadNpz(path_or_builtin);
}

base::StatusOr<std::shared_ptr<const BodyModel>> BodyModel::LoadShared(const std::string& path_or_builtin) {
  if (IsBuiltinName(path_or_builtin)) {
    return std::shared_ptr<const BodyModel>(&Builtin(), [](const BodyModel*) {});  // static: never deleted
  }
  POSEWATCH_ASSIGN_OR_RETURN(BodyModel loaded, LoadNpz(path_or_builtin));
  return std::shared_ptr<const BodyModel>(std::make_shared<const BodyModel>(std::move(loaded)));
}

base::Status BodyModel::AddRegressor(const std::string& name, geometry::MatrixXfR regressor) {
  if (name.empty()) return base::InvalidArgumentError("AddRegressor: expected a non-empty regressor name, found ''");
  if (regressor.rows() < 1) {
    return base::InvalidArgumentError("regressor '" + name + "': expected [J," + std::to_string(num_vertices()) +
                                      "] with J >= 1, found " + Shape2(regressor.rows(), regressor.cols()));
  }
  POSEWATCH_RETURN_IF_ERROR(CheckMatrix(regressor, regressor.rows(), num_vertices(), "regressor '" + name + "'"));
  regressor_rows_[name] = MakeSparseRows(regressor);
  data_.regressors[name] = std::move(regressor);
  return base::Status::Ok();
}

bool BodyModel::HasRegressor(const std::string& name) const { return data_.regressors.count(name) > 0; }

const geometry::MatrixXfR& BodyModel::regressor(const std::string& name) const {
  auto it = data_.regressors.find(name);
  if (it == data_.regressors.end()) throw std::out_of_range("body model '" + data_.name + "' has no regressor '" + name + "'");
  return it->second;
}

std::vector<std::string> BodyModel::RegressorNames() const {
  std::vector<std::string> names;
  for (const auto& [name, r] : data_.regressors) names.push_back(name);
  return names;  // std::map keeps them sorted
}

base::Status BodyModel::CheckForwardInput(const RotationSet& rotations, const float* betas, int num_betas_given,
                                          const void* out) const {
  if (out == nullptr) return base::InvalidArgumentError("BodyModel::Forward: expected a non-null output, found null");
  const int B = num_betas();
  if (num_betas_given < 0 || num_betas_given > B) {
    return base::InvalidArgumentError("BodyModel::Forward: expected at most " + std::to_string(B) + " betas for model '" +
                                      data_.name + "', found " + std::to_string(num_betas_given));
  }
  if (num_betas_given > 0 && betas == nullptr) {
    return base::InvalidArgumentError("BodyModel::Forward: expected betas, found a null pointer with " +
                                      std::to_string(num_betas_given) + " betas");
  }
  for (int i = 0; i < num_betas_given; ++i) {
    if (!std::isfinite(betas[i])) {
      return base::InvalidArgumentError("BodyModel::Forward: expected finite betas, found " + std::to_string(betas[i]) +
                                        " at index " + std::to_string(i));
    }
  }
  for (int k = 0; k < 24; ++k) {
    if (!rotations[static_cast<size_t>(k)].allFinite()) {
      return base::InvalidArgumentError("BodyModel::Forward: expected finite rotations, found a non-finite entry in joint " +
                                        std::to_string(k));
    }
  }
  return base::Status::Ok();
}

namespace {
// Step 4's pose feature: (R_k - I) flattened row-major for joints 1..23.
void PoseFeature(const RotationSet& rotations, float* feature) {
  for (int k = 1; k < 24; ++k) {
    const Eigen::Matrix3f& R = rotations[static_cast<size_t>(k)];
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) feature[9 * (k - 1) + 3 * r + c] = R(r, c) - (r == c ? 1.f : 0.f);
    }
  }
}
}  // namespace

base::Status BodyModel::Forward(const RotationSet& rotations, const float* betas, int num_betas_given,
                                BodyOutput* out) const {
  POSEWATCH_RETURN_IF_ERROR(CheckForwardInput(rotations, betas, num_betas_given, out));
  ForwardUnchecked(rotations, betas, num_betas_given, nullptr, out);
  return base::Status::Ok();
}

base::Status BodyModel::ForwardBatch(const RotationSet* rotations, int64_t n, const float* betas, int num_betas_given,
                                     BodyOutput* outs) const {
  if (n < 0 || (n > 0 && (rotations == nullptr || outs == nullptr))) {
    return base::InvalidArgumentError("BodyModel::ForwardBatch: expected n >= 0 and non-null rotations and outputs, "
                                      "found n = " + std::to_string(n));
  }
  for (int64_t i = 0; i < n; ++i) {
    const base::Status s = CheckForwardInput(rotations[i], betas == nullptr ? nullptr : betas + i * num_betas_given,
                                             num_betas_given, outs + i);
    if (!s.ok()) return s.WithContext("BodyModel::ForwardBatch: sample " + std::to_string(i));
  }
  const auto beta_ptr = [&](int64_t i) { return num_betas_given > 0 ? betas + i * num_betas_given : nullptr; };
  if (posedirs_zero_) {
    for (int64_t i = 0; i < n; ++i) ForwardUnchecked(rotations[i], beta_ptr(i), num_betas_given, nullptr, outs + i);
    return base::Status::Ok();
  }
  // Pose blend shapes of a block of samples in one matrix product: posedirs is read once per block.
  constexpr int64_t kBlock = 16;
  const int64_t V = num_vertices();
  Eigen::MatrixXf features(kNumPoseFeatures, kBlock);
  Eigen::MatrixXf offsets(3 * V, kBlock);
  for (int64_t start = 0; start < n; start += kBlock) {
    const int64_t m = std::min(kBlock, n - start);
    for (int64_t j = 0; j < m; ++j) PoseFeature(rotations[start + j], features.col(j).data());
    offsets.leftCols(m).noalias() = data_.posedirs * features.leftCols(m);
    for (int64_t j = 0; j < m; ++j) {
      ForwardUnchecked(rotations[start + j], beta_ptr(start + j), num_betas_given, offsets.col(j).data(),
                       outs + start + j);
    }
  }
  return base::Status::Ok();
}

void BodyModel::ForwardUnchecked(const RotationSet& rotations, const float* betas, int num_betas_given,
                                 const float* pose_offsets, BodyOutput* out) const {
  const int64_t V = num_vertices();
  if (out->vertices.rows() != V) out->vertices.resize(V, 3);
  if (out->joints.rows() != 24) out->joints.resize(24, 3);

  // 1. v_shaped = v_template + shapedirs * beta (written straight into the output buffer).
  Eigen::Map<Eigen::Matrix<float, Eigen::Dynamic, 1>> v(out->vertices.data(), 3 * V);
  const Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, 1>> vt(data_.v_template.data(), 3 * V);
  Eigen::Matrix<float, 72, 1> J = j_template_;
  if (num_betas_given > 0) {
    const Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, 1>> beta(betas, num_betas_given);
    v.noalias() = vt + data_.shapedirs.leftCols(num_betas_given) * beta;
    // 2. J = J_regressor * v_shaped, using the precomputed linear form.
    J.noalias() += j_shapedirs_.leftCols(num_betas_given) * beta;
  } else {
    v = vt;
  }
  // 4. Pose blend shapes (precomputed by ForwardBatch, or one matrix-vector product here).
  if (!posedirs_zero_) {
    if (pose_offsets != nullptr) {
      v += Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, 1>>(pose_offsets, 3 * V);
    } else {
      Eigen::Matrix<float, kNumPoseFeatures, 1> feature;
      PoseFeature(rotations, feature.data());
      v.noalias() += data_.posedirs * feature;
    }
  }
  // 5-6. Kinematic chain and skinning transforms A_k = [R_w | t_w - R_w J_k], stored 3x4 row-major.
  std::array<Eigen::Matrix3f, 24> Rw;
  std::array<Eigen::Vector3f, 24> tw;
  alignas(32) float A[24][12];
  for (int k = 0; k < 24; ++k) {
    const Eigen::Vector3f Jk = J.segment<3>(3 * k);
    const int p = data_.parents[static_cast<size_t>(k)];
    const Eigen::Matrix3f& Rk = rotations[static_cast<size_t>(k)];
    if (p < 0) {
      Rw[k] = Rk;
      tw[k] = Jk;
    } else {
      const Eigen::Vector3f local_t = Jk - J.segment<3>(3 * p);
      Rw[k] = Rw[static_cast<size_t>(p)] * Rk;
      tw[k] = Rw[static_cast<size_t>(p)] * local_t + tw[static_cast<size_t>(p)];
    }
    const Eigen::Vector3f t = tw[k] - Rw[k] * Jk;
    for (int r = 0; r < 3; ++r) {
      A[k][4 * r + 0] = Rw[k](r, 0);
      A[k][4 * r + 1] = Rw[k](r, 1);
      A[k][4 * r + 2] = Rw[k](r, 2);
      A[k][4 * r + 3] = t(r);
    }
    out->joints.row(k) = tw[k].transpose();
  }
  // 7. v = (sum_k w_vk A_k) [v_posed; 1], sparse over the non-zero weights.
  float* vp = out->vertices.data();
  const int32_t* offsets = skin_.offsets.data();
  const int32_t* cols = skin_.cols.data();
  const float* vals = skin_.values.data();
  for (int64_t i = 0; i < V; ++i) {
    float M[12] = {0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f, 0.f};
    for (int32_t e = offsets[i]; e < offsets[i + 1]; ++e) {
      const float w = vals[e];
      const float* a = A[cols[e]];
      for (int q = 0; q < 12; ++q) M[q] += w * a[q];
    }
    float* p = vp + 3 * i;
    const float x = p[0], y = p[1], z = p[2];
    p[0] = M[0] * x + M[1] * y + M[2] * z + M[3];
    p[1] = M[4] * x + M[5] * y + M[6] * z + M[7];
    p[2] = M[8] * x + M[9] * y + M[10] * z + M[11];
  }
}

base::StatusOr<BodyOutput> BodyModel::ForwardAxisAngle(const std::vector<float>& pose72,
                                                       const std::vector<float>& betas) const {
  if (pose72.size() != 72) {
    return base::InvalidArgumentError("BodyModel::ForwardAxisAngle: expected 72 pose values (24 joints x 3), found " +
                                      std::to_string(pose72.size()));
  }
  for (size_t i = 0; i < pose72.size(); ++i) {
    if (!std::isfinite(pose72[i])) {
      return base::InvalidArgumentError("BodyModel::ForwardAxisAngle: expected finite pose values, found " +
                                        std::to_string(pose72[i]) + " at index " + std::to_string(i));
    }
  }
  if (betas.size() > static_cast<size_t>(num_betas())) {
    return base::InvalidArgumentError("BodyModel::ForwardAxisAngle: expected at most " + std::to_string(num_betas()) +
                                      " betas for model '" + data_.name + "', found " + std::to_string(betas.size()));
  }
  BodyOutput out;
  POSEWATCH_RETURN_IF_ERROR(
      Forward(PoseToRotations(pose72.data()), betas.data(), static_cast<int>(betas.size()), &out));
  return out;
}

base::StatusOr<geometry::Points3f> BodyModel::Regress(const std::string& name, const geometry::Points3f& vertices) const {
  auto it = regressor_rows_.find(name);
  if (it == regressor_rows_.end()) {
    std::string known;
    for (const auto& [n, r] : regressor_rows_) known += (known.empty() ? "" : ", ") + n;
    return base::NotFoundError("body model '" + data_.name + "': no regressor '" + name + "'; known: " +
                               (known.empty() ? "(none)" : known));
  }
  if (vertices.rows() != num_vertices()) {
    return base::InvalidArgumentError("BodyModel::Regress('" + name + "'): expected vertices [" +
                                      std::to_string(num_vertices()) + ",3], found [" + std::to_string(vertices.rows()) +
                                      ",3]");
  }
  const SparseRows& s = it->second;
  const int64_t J = static_cast<int64_t>(s.offsets.size()) - 1;
  geometry::Points3f joints = geometry::Points3f::Zero(J, 3);
  for (int64_t j = 0; j < J; ++j) {
    for (int32_t e = s.offsets[j]; e < s.offsets[j + 1]; ++e) joints.row(j) += s.values[e] * vertices.row(s.cols[e]);
  }
  return joints;
}

geometry::Points3f BodyModel::RegressKinematicJoints(const geometry::Points3f& vertices) const {
  if (vertices.rows() != num_vertices()) {
    throw std::invalid_argument("BodyModel::RegressKinematicJoints: expected " + std::to_string(num_vertices()) +
                                " vertices, found " + std::to_string(vertices.rows()));
  }
  geometry::Points3f joints(24, 3);
  joints.noalias() = data_.j_regressor * vertices;
  return joints;
}

geometry::Points3f BodyModel::ShapedVertices(const float* betas, int n) const {
  n = std::max(0, std::min(n, num_betas()));
  geometry::Points3f v = data_.v_template;
  if (n > 0 && betas != nullptr) {
    Eigen::Map<Eigen::Matrix<float, Eigen::Dynamic, 1>> flat(v.data(), v.size());
    flat.noalias() += data_.shapedirs.leftCols(n) * Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, 1>>(betas, n);
  }
  return v;
}

geometry::Points3f BodyModel::RestJoints(const float* betas, int n) const {
  n = std::max(0, std::min(n, num_betas()));
  Eigen::Matrix<float, 72, 1> J = j_template_;
  if (n > 0 && betas != nullptr) {
    J.noalias() += j_shapedirs_.leftCols(n) * Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, 1>>(betas, n);
  }
  geometry::Points3f joints(24, 3);
  for (int k = 0; k < 24; ++k) joints.row(k) = J.segment<3>(3 * k).transpose();
  return joints;
}

}  // namespace posewatch::body
