#include "posewatch/data/dataset.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <filesystem>
#include <mutex>
#include <numeric>
#include <unordered_map>

#include "posewatch/base/file.h"
#include "posewatch/base/logging.h"
#include "posewatch/io/npy.h"

namespace posewatch::data {
namespace fs = std::filesystem;
using base::Status;
using base::StatusOr;

// Predictions held in memory as float arrays (GraphCMR names), or computed from SPIN's parametric outputs.
struct Dataset::PredictionStore {
  std::string path;
  int64_t num_vertices = 0;
  std::vector<float> vertices;  // [N,V,3] (empty when derived from parameters)
  std::vector<float> camera;    // [N,3]
  std::vector<float> rotmat;    // [N,24,3,3] or empty
  std::vector<float> pose;      // [N,72] or empty (axis-angle)
  std::vector<float> betas;     // [N,K] or empty
  int64_t num_betas = 0;
};

std::string_view ToString(Split split) {
  switch (split) {
    case Split::kTrain: return "train";
    case Split::kValidation: return "val";
    case Split::kTest: return "test";
  }
  return "unknown";
}

Status SplitOptions::Validate() const {
  if (!(train_fraction > 0 && train_fraction < 1)) {
    return base::InvalidArgumentError("train_fraction must be in (0,1), found " + std::to_string(train_fraction));
  }
  if (!(validation_fraction >= 0 && train_fraction + validation_fraction < 1)) {
    return base::InvalidArgumentError("validation_fraction must be >= 0 with train + validation < 1, found " +
                                      std::to_string(validation_fraction));
  }
  return Status::Ok();
}

namespace {

std::string Join(const std::string& root, const std::string& rel) {
  if (rel.empty()) return root;
  if (!rel.empty() && rel[0] == '/') return rel;
  if (root.empty()) return rel;
  return (fs::path(root) / rel).string();
}

// Resolves a path from a JSON spec relative to the spec's folder.
std::string Resolve(const std::string& base_dir, const std::string& p) {
  if (p.empty() || p == "builtin") return p;
  if (p[0] == '/') return p;
  return (fs::path(base_dir) / p).lexically_normal().string();
}

StatusOr<DatasetSpec> SpecFromJson(const std::string& json_path) {
  POSEWATCH_ASSIGN_OR_RETURN(std::string text, base::ReadFileToString(json_path));
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    return base::DataLossError(json_path + ": not valid JSON: " + e.what());
  }
  if (!j.is_object()) return base::InvalidArgumentError(json_path + ": expected a JSON object at top level");
  const std::string dir = fs::path(json_path).parent_path().string();
  DatasetSpec spec;
  static const char* kKnown[] = {"name", "dataset", "predictions", "image_root", "mask_root", "body_model",
                                 "regressor", "in_distribution", "domain", "synthetic"};
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (std::find_if(std::begin(kKnown), std::end(kKnown), [&](const char* k) { return it.key() == k; }) ==
        std::end(kKnown)) {
      return base::InvalidArgumentError(json_path + ": unknown key '" + it.key() +
                                        "' (expected name, dataset, predictions, image_root, mask_root, body_model, "
                                        "regressor, in_distribution, domain)");
    }
  }
  auto get_string = [&](const char* key, std::string* out, bool required) -> Status {
    if (!j.contains(key)) {
      if (required) return base::InvalidArgumentError(json_path + ": missing required key '" + key + "'");
      return Status::Ok();
    }
    if (!j[key].is_string()) return base::InvalidArgumentError(json_path + ": key '" + key + "' must be a string");
    *out = j[key].get<std::string>();
    return Status::Ok();
  };
  POSEWATCH_RETURN_IF_ERROR(get_string("dataset", &spec.dataset_npz, true));
  POSEWATCH_RETURN_IF_ERROR(get_string("name", &spec.name, false));
  POSEWATCH_RETURN_IF_ERROR(get_string("predictions", &spec.predictions, false));
  POSEWATCH_RETURN_IF_ERROR(get_string("image_root", &spec.image_root, false));
  POSEWATCH_RETURN_IF_ERROR(get_string("mask_root", &spec.mask_root, false));
  POSEWATCH_RETURN_IF_ERROR(get_string("body_model", &spec.body_model, false));
  POSEWATCH_RETURN_IF_ERROR(get_string("regressor", &spec.regressor, false));
  POSEWATCH_RETURN_IF_ERROR(get_string("domain", &spec.domain, false));
  if (j.contains("in_distribution")) {
    if (!j["in_distribution"].is_boolean()) {
      return base::InvalidArgumentError(json_path + ": key 'in_distribution' must be true or false");
    }
    spec.in_distribution = j["in_distribution"].get<bool>();
  }
  if (j.contains("synthetic") && j["synthetic"].is_boolean()) spec.synthetic = j["synthetic"].get<bool>();
  spec.dataset_npz = Resolve(dir, spec.dataset_npz);
  spec.predictions = Resolve(dir, spec.predictions);
  spec.image_root = Resolve(dir, spec.image_root.empty() ? "." : spec.image_root);
  spec.mask_root = Resolve(dir, spec.mask_root.empty() ? spec.image_root : spec.mask_root);
  if (spec.body_model.empty()) spec.body_model = "builtin";
  spec.body_model = Resolve(dir, spec.body_model);
  spec.regressor = Resolve(dir, spec.regressor);
  if (spec.name.empty()) spec.name = fs::path(spec.dataset_npz).stem().string();
  return spec;
}

StatusOr<DatasetSpec> SpecFromDirectory(const std::string& dir) {
  if (base::PathExists(dir + "/posewatch.json")) return SpecFromJson(dir + "/posewatch.json");
  DatasetSpec spec;
  spec.dataset_npz = dir + "/dataset.npz";
  if (!base::PathExists(spec.dataset_npz)) {
    return base::NotFoundError(dir + ": not a dataset directory (no dataset.npz and no posewatch.json)");
  }
  if (base::PathExists(dir + "/predictions.npz")) spec.predictions = dir + "/predictions.npz";
  spec.image_root = dir;
  spec.mask_root = dir;
  spec.name = fs::path(dir).lexically_normal().filename().string();
  if (spec.name.empty() || spec.name == ".") spec.name = fs::path(dir).lexically_normal().parent_path().filename();
  const std::string meta_path = dir + "/meta.json";
  if (base::PathExists(meta_path)) {
    POSEWATCH_ASSIGN_OR_RETURN(std::string text, base::ReadFileToString(meta_path));
    try {
      const auto meta = nlohmann::json::parse(text);
      if (meta.contains("domain") && meta["domain"].is_string()) spec.domain = meta["domain"];
      if (meta.contains("body_model") && meta["body_model"].is_string()) spec.body_model = meta["body_model"];
      if (meta.contains("in_distribution") && meta["in_distribution"].is_boolean()) {
        spec.in_distribution = meta["in_distribution"];
      } else if (spec.domain == "street") {
        spec.in_distribution = false;
      }
      spec.synthetic = true;
    } catch (const std::exception& e) {
      return base::DataLossError(meta_path + ": not valid JSON: " + e.what());
    }
  }
  return spec;
}

// Reads a numeric 1-d/2-d key into doubles with a shape check; absent keys are OK when optional.
template <typename T>
Status ReadOptional(const io::NpzReader& npz, const std::string& key, const std::vector<int64_t>& shape,
                    bool* present, io::Array<T>* out);

template <>
Status ReadOptional<double>(const io::NpzReader& npz, const std::string& key, const std::vector<int64_t>& shape,
                            bool* present, io::Array<double>* out) {
  *present = npz.Has(key);
  if (!*present) return Status::Ok();
  POSEWATCH_ASSIGN_OR_RETURN(*out, npz.GetFloat64(key, shape));
  return Status::Ok();
}
template <>
Status ReadOptional<float>(const io::NpzReader& npz, const std::string& key, const std::vector<int64_t>& shape,
                           bool* present, io::Array<float>* out) {
  *present = npz.Has(key);
  if (!*present) return Status::Ok();
  POSEWATCH_ASSIGN_OR_RETURN(*out, npz.GetFloat32(key, shape));
  return Status::Ok();
}

}  // namespace

struct PredictionLoader {
  static Status Load(const std::string& path, int64_t n, const body::BodyModel& model,
                     std::shared_ptr<Dataset::PredictionStore>* out);
};

StatusOr<Dataset> Dataset::Open(const std::string& dir_or_json) {
  std::error_code ec;
  if (!fs::exists(dir_or_json, ec)) return base::NotFoundError(dir_or_json + ": no such file or directory");
  StatusOr<DatasetSpec> spec = fs::is_directory(dir_or_json, ec) ? SpecFromDirectory(dir_or_json)
                                                                    : SpecFromJson(dir_or_json);
  if (!spec.ok()) return spec.status();
  return Open(*spec);
}

StatusOr<Dataset> Dataset::Open(const DatasetSpec& spec_in) {
  Dataset ds;
  ds.spec_ = spec_in;
  const std::string& path = ds.spec_.dataset_npz;
  POSEWATCH_ASSIGN_OR_RETURN(io::NpzReader npz, io::NpzReader::Open(path));

  // Required keys.
  POSEWATCH_ASSIGN_OR_RETURN(std::vector<std::string> imgname, npz.GetStrings("imgname", {-1}));
  const int64_t n = static_cast<int64_t>(imgname.size());
  POSEWATCH_ASSIGN_OR_RETURN(io::Array<double> center, npz.GetFloat64("center", {n, 2}));
  POSEWATCH_ASSIGN_OR_RETURN(io::Array<double> scale, npz.GetFloat64("scale", {n}));

  // Optional keys (GraphCMR/SPIN layout, conventions §1).
  bool has_s = false, has_part = false, has_pose = false, has_shape = false, has_flag = false;
  io::Array<float> s_arr, part_arr, pose_arr, shape_arr;
  io::Array<double> flag_arr;
  POSEWATCH_RETURN_IF_ERROR(ReadOptional(npz, "S", {n, 24, 4}, &has_s, &s_arr));
  POSEWATCH_RETURN_IF_ERROR(ReadOptional(npz, "part", {n, 24, 3}, &has_part, &part_arr));
  POSEWATCH_RETURN_IF_ERROR(ReadOptional(npz, "pose", {n, 72}, &has_pose, &pose_arr));
  POSEWATCH_RETURN_IF_ERROR(ReadOptional(npz, "shape", {n, -1}, &has_shape, &shape_arr));
  POSEWATCH_RETURN_IF_ERROR(ReadOptional(npz, "has_smpl", {n}, &has_flag, &flag_arr));
  if (has_pose != has_shape) {
    return base::InvalidArgumentError(path + ": keys 'pose' and 'shape' must come together; found only '" +
                                      std::string(has_pose ? "pose" : "shape") + "'");
  }
  std::vector<std::string> maskname, gender, failure;
  if (npz.Has("maskname")) { POSEWATCH_ASSIGN_OR_RETURN(maskname, npz.GetStrings("maskname", {n})); }
  if (npz.Has("gender")) { POSEWATCH_ASSIGN_OR_RETURN(gender, npz.GetStrings("gender", {n})); }
  if (npz.Has("failure_mode")) { POSEWATCH_ASSIGN_OR_RETURN(failure, npz.GetStrings("failure_mode", {n})); }
  io::Array<int64_t> seq, frame;
  const bool has_seq = npz.Has("seq_id"), has_frame = npz.Has("frame");
  if (has_seq) { POSEWATCH_ASSIGN_OR_RETURN(seq, npz.GetInt64("seq_id", {n})); }
  if (has_frame) { POSEWATCH_ASSIGN_OR_RETURN(frame, npz.GetInt64("frame", {n})); }
  for (const std::string& key : npz.keys()) {
    if (key.rfind("difficulty_", 0) == 0) {
      POSEWATCH_ASSIGN_OR_RETURN(io::Array<double> f, npz.GetFloat64(key, {n}));
      ds.hidden_[key.substr(11)] = std::move(f.data);
    }
  }
  ds.failure_modes_ = std::move(failure);

  const int64_t k_betas = has_shape ? shape_arr.dim(1) : 0;
  ds.samples_.resize(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    Sample& s = ds.samples_[static_cast<size_t>(i)];
    s.index = i;
    s.imgname = imgname[static_cast<size_t>(i)];
    s.crop.center_px = Eigen::Vector2d(center.data[2 * i], center.data[2 * i + 1]);
    s.crop.scale = scale.data[i];
    if (has_s) {
      s.has_joints3d = true;
      std::copy_n(s_arr.data.data() + i * 96, 96, s.joints3d.data());
    }
    if (has_part) {
      s.has_joints2d = true;
      std::copy_n(part_arr.data.data() + i * 72, 72, s.joints2d.data());
    }
    if (has_pose) {
      s.has_smpl = has_flag ? flag_arr.data[i] != 0 : true;
      std::copy_n(pose_arr.data.data() + i * 72, 72, s.pose.data());
      s.betas.assign(shape_arr.data.begin() + i * k_betas, shape_arr.data.begin() + (i + 1) * k_betas);
    }
    if (!maskname.empty()) s.maskname = maskname[static_cast<size_t>(i)];
    if (!gender.empty()) s.gender = gender[static_cast<size_t>(i)];
    if (has_seq) s.seq_id = seq.data[i];
    if (has_frame) s.frame = frame.data[i];
  }

  // Body model (+ optional regressor override).
  if (ds.spec_.body_model.empty() || ds.spec_.body_model == "builtin") {
    if (ds.spec_.regressor.empty()) {
      ds.body_model_ = std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const body::BodyModel*) {});
    } else {
      auto model = std::make_shared<body::BodyModel>(body::BodyModel::Builtin());
      POSEWATCH_RETURN_IF_ERROR(model->LoadRegressorNpy("h36m", ds.spec_.regressor));
      ds.body_model_ = model;
    }
  } else {
    POSEWATCH_ASSIGN_OR_RETURN(body::BodyModel loaded, body::BodyModel::LoadNpz(ds.spec_.body_model));
    auto model = std::make_shared<body::BodyModel>(std::move(loaded));
    if (!ds.spec_.regressor.empty()) POSEWATCH_RETURN_IF_ERROR(model->LoadRegressorNpy("h36m", ds.spec_.regressor));
    ds.body_model_ = model;
  }
  if (has_pose && k_betas > ds.body_model_->num_betas()) {
    return base::InvalidArgumentError(path + ": key 'shape' has " + std::to_string(k_betas) +
                                      " betas, the body model '" + ds.spec_.body_model + "' has only " +
                                      std::to_string(ds.body_model_->num_betas()));
  }

  if (!ds.spec_.predictions.empty()) {
    std::shared_ptr<PredictionStore> store;
    POSEWATCH_RETURN_IF_ERROR(PredictionLoader::Load(ds.spec_.predictions, n, *ds.body_model_, &store));
    ds.predictions_ = store;
  }
  return ds;
}

Status PredictionLoader::Load(const std::string& path, int64_t n, const body::BodyModel& model,
                              std::shared_ptr<Dataset::PredictionStore>* out) {
  auto store = std::make_shared<Dataset::PredictionStore>();
  store->path = path;
  POSEWATCH_ASSIGN_OR_RETURN(io::NpzReader npz, io::NpzReader::Open(path));
  auto count_error = [&](const std::string& key, int64_t found) {
    return base::InvalidArgumentError(path + ": key '" + key + "' holds " + std::to_string(found) +
                                      " samples, the dataset has " + std::to_string(n));
  };
  // GraphCMR names first, SPIN's --result_file names second.
  const std::string cam_key = npz.Has("pred_camera") ? "pred_camera" : (npz.Has("camera") ? "camera" : "");
  if (cam_key.empty()) {
    return base::NotFoundError(path + ": no camera key (expected 'pred_camera' (GraphCMR) or 'camera' (SPIN))");
  }
  {
    POSEWATCH_ASSIGN_OR_RETURN(io::NpyArray raw, npz.Read(cam_key));
    if (raw.ndim() != 2 || raw.shape()[1] != 3) {
      return base::InvalidArgumentError(path + ": key '" + cam_key + "': expected shape [N,3], found " +
                                        io::ShapeToString(raw.shape()));
    }
    if (raw.shape()[0] != n) return count_error(cam_key, raw.shape()[0]);
    POSEWATCH_ASSIGN_OR_RETURN(store->camera, raw.ToFloat32());
  }
  const int64_t v = model.num_vertices();
  if (npz.Has("pred_vertices")) {
    POSEWATCH_ASSIGN_OR_RETURN(io::NpyArray raw, npz.Read("pred_vertices"));
    if (raw.ndim() != 3 || raw.shape()[2] != 3) {
      return base::InvalidArgumentError(path + ": key 'pred_vertices': expected shape [N,V,3], found " +
                                        io::ShapeToString(raw.shape()));
    }
    if (raw.shape()[0] != n) return count_error("pred_vertices", raw.shape()[0]);
    if (raw.shape()[1] != v) {
      return base::InvalidArgumentError(path + ": key 'pred_vertices' has " + std::to_string(raw.shape()[1]) +
                                        " vertices per mesh, the body model has " + std::to_string(v) +
                                        " (use --body-model / \"body_model\" to name the model the estimator used)");
    }
    POSEWATCH_ASSIGN_OR_RETURN(store->vertices, raw.ToFloat32());
  }
  store->num_vertices = v;
  const std::string rot_key = npz.Has("pred_rotmat") ? "pred_rotmat" : "";
  if (!rot_key.empty()) {
    POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> r, npz.GetFloat32(rot_key, {n, 24, 3, 3}));
    store->rotmat = std::move(r.data);
  } else if (npz.Has("pose")) {  // SPIN: pose is [N,24,3,3] rotation matrices or [N,72] axis-angle
    POSEWATCH_ASSIGN_OR_RETURN(io::NpyArray raw, npz.Read("pose"));
    if (raw.ndim() == 4) {
      POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> r, npz.GetFloat32("pose", {n, 24, 3, 3}));
      store->rotmat = std::move(r.data);
    } else {
      POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> p, npz.GetFloat32("pose", {n, 72}));
      store->pose = std::move(p.data);
    }
  }
  const std::string betas_key = npz.Has("pred_betas") ? "pred_betas" : (npz.Has("betas") ? "betas" : "");
  if (!betas_key.empty()) {
    POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> b, npz.GetFloat32(betas_key, {n, -1}));
    store->num_betas = b.dim(1);
    store->betas = std::move(b.data);
  }
  if (store->vertices.empty() && (store->betas.empty() || (store->rotmat.empty() && store->pose.empty()))) {
    return base::NotFoundError(path + ": no meshes: expected 'pred_vertices' (GraphCMR) or pose + betas (SPIN)");
  }
  if (store->num_betas > model.num_betas()) {
    return base::InvalidArgumentError(path + ": key '" + betas_key + "' has " + std::to_string(store->num_betas) +
                                      " betas, the body model has " + std::to_string(model.num_betas()));
  }
  *out = std::move(store);
  return Status::Ok();
}

bool Dataset::has_predictions() const { return predictions_ != nullptr; }

StatusOr<Prediction> Dataset::prediction(int64_t i) const {
  if (!predictions_) return base::FailedPreconditionError(spec_.dataset_npz + ": dataset has no predictions file");
  if (i < 0 || i >= size()) {
    return base::OutOfRangeError("sample " + std::to_string(i) + " out of range [0," + std::to_string(size()) + ")");
  }
  const PredictionStore& p = *predictions_;
  Prediction out;
  const float* c = p.camera.data() + 3 * i;
  out.camera.s = c[0];
  out.camera.tx = c[1];
  out.camera.ty = c[2];
  if (!p.rotmat.empty()) {
    body::RotationSet r;
    for (int j = 0; j < 24; ++j) {
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) r[j](a, b) = p.rotmat[static_cast<size_t>(((i * 24 + j) * 3 + a) * 3 + b)];
    }
    out.rotmat = r;
  } else if (!p.pose.empty()) {
    out.rotmat = body::PoseToRotations(p.pose.data() + 72 * i);
  }
  if (!p.betas.empty()) {
    out.betas = std::vector<float>(p.betas.begin() + i * p.num_betas, p.betas.begin() + (i + 1) * p.num_betas);
  }
  if (!p.vertices.empty()) {
    out.vertices = Eigen::Map<const geometry::Points3f>(p.vertices.data() + i * p.num_vertices * 3, p.num_vertices, 3);
  } else {
    body::BodyOutput bo;
    POSEWATCH_RETURN_IF_ERROR(body_model_->Forward(*out.rotmat, out.betas->data(), static_cast<int>(out.betas->size()), &bo));
    out.vertices = std::move(bo.vertices);
  }
  return out;
}

StatusOr<cv::Mat> Dataset::LoadImage(int64_t i) const {
  const std::string path = Join(spec_.image_root, sample(i).imgname);
  cv::Mat img;
  try {
    img = cv::imread(path, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    return base::DataLossError(path + ": cannot decode image: " + e.what());
  }
  if (img.empty()) {
    if (!base::PathExists(path)) return base::NotFoundError(path + ": image listed in 'imgname' does not exist");
    return base::DataLossError(path + ": cannot decode image");
  }
  return img;
}

StatusOr<cv::Mat> Dataset::LoadMask(int64_t i) const {
  const Sample& s = sample(i);
  if (s.maskname.empty()) return base::NotFoundError(spec_.dataset_npz + ": sample " + std::to_string(i) + " has no mask");
  const std::string path = Join(spec_.mask_root, s.maskname);
  cv::Mat m;
  try {
    m = cv::imread(path, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    return base::DataLossError(path + ": cannot decode mask: " + e.what());
  }
  if (m.empty()) {
    if (!base::PathExists(path)) return base::NotFoundError(path + ": mask listed in 'maskname' does not exist");
    return base::DataLossError(path + ": cannot decode mask");
  }
  return m;
}

std::vector<int64_t> Dataset::SequenceOrder() const {
  std::vector<int64_t> order(samples_.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int64_t a, int64_t b) {
    const Sample& x = samples_[static_cast<size_t>(a)];
    const Sample& y = samples_[static_cast<size_t>(b)];
    if (x.seq_id != y.seq_id) return x.seq_id < y.seq_id;
    if (x.frame != y.frame) return x.frame < y.frame;
    return a < b;
  });
  return order;
}

Status Dataset::CheckImagesExist() const {
  int64_t missing = 0;
  std::string first;
  for (const Sample& s : samples_) {
    const std::string p = Join(spec_.image_root, s.imgname);
    if (!base::PathExists(p)) {
      if (missing == 0) first = p;
      ++missing;
    }
  }
  if (missing > 0) {
    return base::NotFoundError(spec_.dataset_npz + ": " + std::to_string(missing) + " of " +
                               std::to_string(size()) + " listed images are missing under image root '" +
                               spec_.image_root + "'; first missing: " + first);
  }
  return Status::Ok();
}

std::vector<Split> SplitBySequence(const Dataset& dataset, const SplitOptions& options) {
  const int64_t n = dataset.size();
  std::vector<Split> out(static_cast<size_t>(n), Split::kTest);
  // Group samples by sequence in order of first appearance; a sample without a sequence is its own group.
  std::vector<std::vector<int64_t>> groups;
  std::unordered_map<int64_t, size_t> group_of;
  for (int64_t i = 0; i < n; ++i) {
    const int64_t seq = dataset.sample(i).seq_id;
    if (seq < 0) {
      groups.push_back({i});
      continue;
    }
    auto it = group_of.find(seq);
    if (it == group_of.end()) {
      group_of[seq] = groups.size();
      groups.push_back({i});
    } else {
      groups[it->second].push_back(i);
    }
  }
  const double train_end = options.train_fraction * static_cast<double>(n);
  const double val_end = (options.train_fraction + options.validation_fraction) * static_cast<double>(n);
  int64_t assigned = 0;
  for (const auto& g : groups) {
    // A group goes to the split its first sample's position falls in.
    const double pos = static_cast<double>(assigned);
    const Split s = pos < train_end ? Split::kTrain : (pos < val_end ? Split::kValidation : Split::kTest);
    for (int64_t i : g) out[static_cast<size_t>(i)] = s;
    assigned += static_cast<int64_t>(g.size());
  }
  return out;
}

}  // namespace posewatch::data
