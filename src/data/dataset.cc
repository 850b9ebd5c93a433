#include "posewatch/data/dataset.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <list>
#include <mutex>
#include <numeric>
#include <unordered_map>

#include "posewatch/base/file.h"
#include "posewatch/base/json_reader.h"
#include "posewatch/base/quote.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/threads.h"
#include "posewatch/io/image_header.h"
#include "posewatch/io/npy.h"

namespace posewatch::data {
namespace fs = std::filesystem;
using base::Status;
using base::StatusOr;

namespace internal {

// The rows of one predictions file, as float arrays (GraphCMR or SPIN names, already resolved).
struct PredictionChunk {
  int64_t rows = 0;
  std::vector<float> vertices;  // [rows,V,3] of the chosen mesh; empty when derived from parameters
  std::vector<float> camera;    // [rows,3]
  std::vector<float> rotmat;    // [rows,24,3,3] or empty
  std::vector<float> pose;      // [rows,72] axis-angle or empty (used when rotmat is empty)
  std::vector<float> betas;     // [rows,B] or empty
  int64_t num_betas = 0;
  std::vector<float> features;  // [rows,F] pred_features or empty
  int64_t num_features = 0;
};

}  // namespace internal
using internal::PredictionChunk;

// Predictions: one chunk per file. A single file is loaded at Open and pinned; the batches of a folder are loaded
// on first use and kept in a small most-recently-used cache.
struct Dataset::PredictionStore {
  std::string path;                 // the .npz or the folder
  std::vector<std::string> files;   // [F]
  std::vector<int64_t> begin;       // [F+1] first row of each file; begin[F] = N
  int64_t num_vertices = 0;
  int model_num_betas = 0;
  MeshSource source = MeshSource::kAuto;  // resolved (never kAuto)
  std::shared_ptr<const PredictionChunk> pinned;
  size_t capacity = 4;
  mutable std::mutex mutex;
  mutable std::list<std::pair<size_t, std::shared_ptr<const PredictionChunk>>> cache;  // most recent first

  StatusOr<std::shared_ptr<const PredictionChunk>> Chunk(size_t f) const;
};

std::string_view ToString(Split split) {
  switch (split) {
    case Split::kTrain: return "train";
    case Split::kValidation: return "val";
    case Split::kTest: return "test";
  }
  return "unknown";
}

std::string_view ToString(MeshSource source) {
  switch (source) {
    case MeshSource::kAuto: return "auto";
    case MeshSource::kPredVertices: return "pred_vertices";
    case MeshSource::kPredVerticesSmpl: return "pred_vertices_smpl";
    case MeshSource::kParameters: return "parameters";
  }
  return "unknown";
}

StatusOr<MeshSource> MeshSourceFromString(std::string_view name) {
  for (MeshSource m : {MeshSource::kAuto, MeshSource::kPredVertices, MeshSource::kPredVerticesSmpl,
                       MeshSource::kParameters}) {
    if (name == ToString(m)) return m;
  }
  return base::InvalidArgumentError("mesh source: expected auto, pred_vertices, pred_vertices_smpl or parameters, "
                                    "found " + base::QuoteForMessage(name));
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

bool DatasetOverrides::empty() const {
  return name.empty() && predictions.empty() && image_root.empty() && mask_root.empty() && body_model.empty() &&
         body_model_male.empty() && body_model_female.empty() && regressor.empty() && mesh.empty();
}

Status DatasetOverrides::ApplyTo(DatasetSpec* spec) const {
  if (!mesh.empty()) {
    POSEWATCH_ASSIGN_OR_RETURN(spec->mesh, MeshSourceFromString(mesh));
  }
  if (!name.empty()) spec->name = name;
  if (!predictions.empty()) spec->predictions = predictions;
  if (!image_root.empty()) {
    // A mask root that followed the image root keeps following it.
    if (mask_root.empty() && spec->mask_root == spec->image_root) spec->mask_root = image_root;
    spec->image_root = image_root;
  }
  if (!mask_root.empty()) spec->mask_root = mask_root;
  if (!body_model.empty()) spec->body_model = body_model;
  if (!body_model_male.empty()) spec->body_model_male = body_model_male;
  if (!body_model_female.empty()) spec->body_model_female = body_model_female;
  if (!regressor.empty()) spec->regressor = regressor;
  return Status::Ok();
}

namespace {

std::string Join(const std::string& root, const std::string& rel) {
  if (rel.empty()) return root;
  if (rel[0] == '/') return rel;
  if (root.empty()) return rel;
  return (fs::path(root) / rel).string();
}

// Resolves a path from a JSON spec relative to the spec's folder.
std::string Resolve(const std::string& base_dir, const std::string& p) {
  if (p.empty() || p == "builtin" || p == "posewatch-body") return p;
  if (p[0] == '/') return p;
  return (fs::path(base_dir) / p).lexically_normal().string();
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

StatusOr<DatasetSpec> SpecFromJson(const std::string& json_path) {
  POSEWATCH_ASSIGN_OR_RETURN(nlohmann::json j, base::ReadJsonFile(json_path));
  if (!j.is_object()) return base::InvalidArgumentError(json_path + ": expected a JSON object at top level");
  std::string dir = fs::path(json_path).parent_path().string();
  if (dir.empty()) dir = ".";
  DatasetSpec spec;
  static const char* kKnown[] = {"name",           "dataset",           "predictions", "image_root",
                                 "mask_root",      "body_model",        "body_model_male",
                                 "body_model_female", "regressor",      "mesh",        "in_distribution",
                                 "domain",         "synthetic"};
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (std::find_if(std::begin(kKnown), std::end(kKnown), [&](const char* k) { return it.key() == k; }) ==
        std::end(kKnown)) {
      return base::InvalidArgumentError(json_path + ": unknown key " + base::QuoteForMessage(it.key()) +
                                        " (expected name, dataset, predictions, image_root, mask_root, body_model, "
                                        "body_model_male, body_model_female, regressor, mesh, in_distribution, "
                                        "domain, synthetic)");
    }
  }
  auto get_string = [&](const char* key, std::string* out, bool required) -> Status {
    if (!j.contains(key)) {
      if (required) return base::InvalidArgumentError(json_path + ": missing required key '" + key + "'");
      return Status::Ok();
    }
    if (!j[key].is_string()) {
      return base::InvalidArgumentError(json_path + ": key '" + key + "': expected a string, found " +
                                        std::string(j[key].type_name()));
    }
    *out = j[key].get<std::string>();
    return Status::Ok();
  };
  auto get_bool = [&](const char* key, bool* out) -> Status {
    if (!j.contains(key)) return Status::Ok();
    if (!j[key].is_boolean()) {
      return base::InvalidArgumentError(json_path + ": key '" + key + "': expected true or false, found " +
                                        std::string(j[key].type_name()));
    }
    *out = j[key].get<bool>();
    return Status::Ok();
  };
  std::string mesh;
  POSEWATCH_RETURN_IF_ERROR(get_string("dataset", &spec.dataset_npz, true));
  POSEWATCH_RETURN_IF_ERROR(get_string("name", &spec.name, false));
  POSEWATCH_RETURN_IF_ERROR(get_string("predictions", &spec.predictions, false));
  POSEWATCH_RETURN_IF_ERROR(get_string("image_root", &spec.image_root, false));
  POSEWATCH_RETURN_IF_ERROR(get_string("mask_root", &spec.mask_root, false));
  POSEWATCH_RETURN_IF_ERROR(get_string("body_model", &spec.body_model, false));
  POSEWATCH_RETURN_IF_ERROR(get_string("body_model_male", &spec.body_model_male, false));
  POSEWATCH_RETURN_IF_ERROR(get_string("body_model_female", &spec.body_model_female, false));
  POSEWATCH_RETURN_IF_ERROR(get_string("regressor", &spec.regressor, false));
  POSEWATCH_RETURN_IF_ERROR(get_string("mesh", &mesh, false));
  POSEWATCH_RETURN_IF_ERROR(get_string("domain", &spec.domain, false));
  POSEWATCH_RETURN_IF_ERROR(get_bool("in_distribution", &spec.in_distribution));
  POSEWATCH_RETURN_IF_ERROR(get_bool("synthetic", &spec.synthetic));
  if (!mesh.empty()) {
    StatusOr<MeshSource> m = MeshSourceFromString(mesh);
    if (!m.ok()) return base::InvalidArgumentError(json_path + ": key 'mesh': " + m.status().message());
    spec.mesh = *m;
  }
  spec.dataset_npz = Resolve(dir, spec.dataset_npz);
  spec.predictions = Resolve(dir, spec.predictions);
  spec.image_root = Resolve(dir, spec.image_root.empty() ? "." : spec.image_root);
  spec.mask_root = spec.mask_root.empty() ? spec.image_root : Resolve(dir, spec.mask_root);
  if (spec.body_model.empty()) spec.body_model = "builtin";
  spec.body_model = Resolve(dir, spec.body_model);
  spec.body_model_male = Resolve(dir, spec.body_model_male);
  spec.body_model_female = Resolve(dir, spec.body_model_female);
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
    POSEWATCH_ASSIGN_OR_RETURN(const nlohmann::json meta, base::ReadJsonFile(meta_path));
    if (meta.is_object()) {
      if (meta.contains("domain") && meta["domain"].is_string()) spec.domain = meta["domain"];
      if (meta.contains("body_model") && meta["body_model"].is_string()) spec.body_model = meta["body_model"];
      if (meta.contains("in_distribution") && meta["in_distribution"].is_boolean()) {
        spec.in_distribution = meta["in_distribution"];
      } else if (spec.domain == "street") {
        spec.in_distribution = false;
      }
      spec.synthetic = true;
    }
  }
  return spec;
}

DatasetSpec SpecFromNpz(const std::string& npz_path) {
  DatasetSpec spec;
  spec.dataset_npz = npz_path;
  std::string dir = fs::path(npz_path).parent_path().string();
  if (dir.empty()) dir = ".";
  spec.image_root = dir;
  spec.mask_root = dir;
  spec.name = fs::path(npz_path).stem().string();
  return spec;
}

// Reads an optional numeric key with a shape check; absent keys are OK.
template <typename T>
Status ReadOptional(const io::NpzReader& npz, const std::string& key, const std::vector<int64_t>& shape,
                    bool* present, io::Array<T>* out) {
  *present = npz.Has(key);
  if (!*present) return Status::Ok();
  if constexpr (std::is_same_v<T, double>) {
    POSEWATCH_ASSIGN_OR_RETURN(*out, npz.GetFloat64(key, shape));
  } else {
    POSEWATCH_ASSIGN_OR_RETURN(*out, npz.GetFloat32(key, shape));
  }
  return Status::Ok();
}

// "batch_2.npz" < "batch_10.npz": runs of digits compare by value, everything else byte-wise.
bool NaturalLess(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const bool da = std::isdigit(static_cast<unsigned char>(a[i])) != 0;
    const bool db = std::isdigit(static_cast<unsigned char>(b[j])) != 0;
    if (da && db) {
      size_t ie = i, je = j;
      while (ie < a.size() && std::isdigit(static_cast<unsigned char>(a[ie]))) ++ie;
      while (je < b.size() && std::isdigit(static_cast<unsigned char>(b[je]))) ++je;
      size_t is = i, js = j;  // skip leading zeros
      while (is + 1 < ie && a[is] == '0') ++is;
      while (js + 1 < je && b[js] == '0') ++js;
      if (ie - is != je - js) return ie - is < je - js;
      const int c = a.compare(is, ie - is, b, js, je - js);
      if (c != 0) return c < 0;
      if (ie - i != je - j) return ie - i > je - j;  // more leading zeros first: "01" < "1"
      i = ie;
      j = je;
    } else {
      if (a[i] != b[j]) return static_cast<unsigned char>(a[i]) < static_cast<unsigned char>(b[j]);
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

const char* CameraKey(const io::NpzReader& npz) {
  if (npz.Has("pred_camera")) return "pred_camera";
  if (npz.Has("camera")) return "camera";
  return nullptr;
}

// Which keys of a predictions file hold rotations / betas (GraphCMR first, then SPIN, then the synthetic set).
struct ParamKeys {
  std::string rotmat;  // [N,24,3,3]
  std::string pose;    // [N,72]
  std::string betas;   // [N,B]
};

StatusOr<ParamKeys> FindParamKeys(const io::NpzReader& npz) {
  ParamKeys k;
  if (npz.Has("pred_rotmat")) {
    k.rotmat = "pred_rotmat";
  } else if (npz.Has("pose")) {  // SPIN's result file: (N,72) axis-angle; some forks save (N,24,3,3)
    POSEWATCH_ASSIGN_OR_RETURN(io::NpyArray raw, npz.Read("pose"));
    if (raw.ndim() == 4) {
      k.rotmat = "pose";
    } else {
      k.pose = "pose";
    }
  } else if (npz.Has("pred_pose")) {
    k.pose = "pred_pose";
  }
  if (npz.Has("pred_betas")) {
    k.betas = "pred_betas";
  } else if (npz.Has("betas")) {
    k.betas = "betas";
  }
  return k;
}

const char* VerticesKey(MeshSource source) {
  switch (source) {
    case MeshSource::kPredVertices: return "pred_vertices";
    case MeshSource::kPredVerticesSmpl: return "pred_vertices_smpl";
    default: return nullptr;
  }
}

// Reads and validates one predictions file holding `rows` samples.
StatusOr<std::shared_ptr<const PredictionChunk>> LoadChunk(const std::string& path, int64_t rows,
                                                           int64_t num_vertices, int model_num_betas,
                                                           MeshSource source) {
  POSEWATCH_ASSIGN_OR_RETURN(io::NpzReader npz, io::NpzReader::Open(path));
  auto chunk = std::make_shared<PredictionChunk>();
  chunk->rows = rows;
  const char* cam_key = CameraKey(npz);
  if (cam_key == nullptr) {
    return base::NotFoundError(path + ": no camera key (expected 'pred_camera' (GraphCMR) or 'camera' (SPIN))");
  }
  {
    POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> c, npz.GetFloat32(cam_key, {rows, 3}));
    chunk->camera = std::move(c.data);
  }
  if (const char* vkey = VerticesKey(source)) {
    if (!npz.Has(vkey)) {
      return base::NotFoundError(path + ": key '" + vkey + "' is missing (the mesh source is '" +
                                 std::string(ToString(source)) + "')");
    }
    POSEWATCH_ASSIGN_OR_RETURN(io::NpyArray raw, npz.Read(vkey));
    if (raw.ndim() != 3 || raw.shape()[2] != 3) {
      return base::InvalidArgumentError(path + ": key '" + vkey + "': expected shape [N,V,3], found " +
                                        io::ShapeToString(raw.shape()));
    }
    if (raw.shape()[0] != rows) {
      return base::InvalidArgumentError(path + ": key '" + vkey + "' holds " + std::to_string(raw.shape()[0]) +
                                        " samples, key '" + cam_key + "' holds " + std::to_string(rows));
    }
    if (raw.shape()[1] != num_vertices) {
      return base::InvalidArgumentError(path + ": key '" + vkey + "' has " + std::to_string(raw.shape()[1]) +
                                        " vertices per mesh, the body model has " + std::to_string(num_vertices) +
                                        " (use --body-model / \"body_model\" to name the model the estimator used)");
    }
    POSEWATCH_ASSIGN_OR_RETURN(chunk->vertices, raw.ToFloat32());
  }
  POSEWATCH_ASSIGN_OR_RETURN(ParamKeys keys, FindParamKeys(npz));
  if (!keys.rotmat.empty()) {
    POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> r, npz.GetFloat32(keys.rotmat, {rows, 24, 3, 3}));
    chunk->rotmat = std::move(r.data);
  } else if (!keys.pose.empty()) {
    POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> p, npz.GetFloat32(keys.pose, {rows, 72}));
    chunk->pose = std::move(p.data);
  }
  if (!keys.betas.empty()) {
    POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> b, npz.GetFloat32(keys.betas, {rows, -1}));
    chunk->num_betas = b.dim(1);
    chunk->betas = std::move(b.data);
    if (chunk->num_betas > model_num_betas) {
      return base::InvalidArgumentError(path + ": key '" + keys.betas + "' has " + std::to_string(chunk->num_betas) +
                                        " betas, the body model has " + std::to_string(model_num_betas));
    }
  }
  if (npz.Has("pred_features")) {
    POSEWATCH_ASSIGN_OR_RETURN(io::Array<float> f, npz.GetFloat32("pred_features", {rows, -1}));
    chunk->num_features = f.dim(1);
    chunk->features = std::move(f.data);
  }
  if (source == MeshSource::kParameters && (chunk->betas.empty() || (chunk->rotmat.empty() && chunk->pose.empty()))) {
    return base::NotFoundError(path + ": the mesh source is 'parameters' but the file lacks " +
                               std::string(chunk->betas.empty() ? "betas ('pred_betas' or 'betas')"
                                                                : "rotations ('pred_rotmat' or 'pose')"));
  }
  return std::shared_ptr<const PredictionChunk>(std::move(chunk));
}

}  // namespace

StatusOr<std::shared_ptr<const PredictionChunk>> Dataset::PredictionStore::Chunk(size_t f) const {
  if (pinned) return pinned;
  {
    std::lock_guard<std::mutex> lock(mutex);
    for (auto it = cache.begin(); it != cache.end(); ++it) {
      if (it->first == f) {
        if (it != cache.begin()) cache.splice(cache.begin(), cache, it);
        return cache.front().second;
      }
    }
  }
  POSEWATCH_ASSIGN_OR_RETURN(std::shared_ptr<const PredictionChunk> chunk,
                             LoadChunk(files[f], begin[f + 1] - begin[f], num_vertices, model_num_betas, source));
  std::lock_guard<std::mutex> lock(mutex);
  for (const auto& entry : cache) {
    if (entry.first == f) return entry.second;  // another thread loaded it meanwhile
  }
  cache.emplace_front(f, chunk);
  while (cache.size() > capacity) cache.pop_back();
  return chunk;
}

struct PredictionLoader {
  static Status Load(const DatasetSpec& spec, int64_t n, const body::BodyModel& model,
                     std::shared_ptr<Dataset::PredictionStore>* out);
};

Status PredictionLoader::Load(const DatasetSpec& spec, int64_t n, const body::BodyModel& model,
                              std::shared_ptr<Dataset::PredictionStore>* out) {
  const std::string& path = spec.predictions;
  auto store = std::make_shared<Dataset::PredictionStore>();
  store->path = path;
  store->num_vertices = model.num_vertices();
  store->model_num_betas = model.num_betas();
  std::error_code ec;
  const bool is_folder = fs::is_directory(path, ec);
  if (is_folder) {
    for (const auto& entry : fs::directory_iterator(path, ec)) {
      if (entry.is_regular_file() && entry.path().extension() == ".npz") store->files.push_back(entry.path().string());
    }
    if (ec) return base::NotFoundError(path + ": cannot list the predictions folder: " + ec.message());
    std::sort(store->files.begin(), store->files.end(), NaturalLess);
    if (store->files.empty()) return base::NotFoundError(path + ": the predictions folder holds no .npz files");
  } else {
    if (!fs::exists(path, ec)) return base::NotFoundError(path + ": predictions file does not exist");
    store->files.push_back(path);
  }

  // Rows per file from the camera key (a cheap read); the first file decides the mesh source.
  store->begin.push_back(0);
  for (const std::string& file : store->files) {
    POSEWATCH_ASSIGN_OR_RETURN(io::NpzReader npz, io::NpzReader::Open(file));
    const char* cam_key = CameraKey(npz);
    if (cam_key == nullptr) {
      return base::NotFoundError(file + ": no camera key (expected 'pred_camera' (GraphCMR) or 'camera' (SPIN))");
    }
    POSEWATCH_ASSIGN_OR_RETURN(io::NpyArray cam, npz.Read(cam_key));
    if (cam.ndim() != 2 || cam.shape()[1] != 3) {
      return base::InvalidArgumentError(file + ": key '" + cam_key + "': expected shape [N,3], found " +
                                        io::ShapeToString(cam.shape()));
    }
    if (!is_folder && cam.shape()[0] != n) {
      return base::InvalidArgumentError(file + ": key '" + cam_key + "' holds " + std::to_string(cam.shape()[0]) +
                                        " samples, the dataset '" + spec.dataset_npz + "' has " + std::to_string(n));
    }
    if (store->begin.size() == 1) {
      MeshSource source = spec.mesh;
      if (source == MeshSource::kAuto) {
        if (npz.Has("pred_vertices")) {
          source = MeshSource::kPredVertices;
        } else if (npz.Has("pred_vertices_smpl")) {
          source = MeshSource::kPredVerticesSmpl;
        } else {
          source = MeshSource::kParameters;
          POSEWATCH_ASSIGN_OR_RETURN(ParamKeys keys, FindParamKeys(npz));
          if (keys.betas.empty() || (keys.rotmat.empty() && keys.pose.empty())) {
            return base::NotFoundError(file + ": no meshes: expected 'pred_vertices' (GraphCMR) or rotations and "
                                       "betas ('pred_rotmat'/'pose' and 'pred_betas'/'betas', SPIN)");
          }
        }
      }
      store->source = source;
    }
    store->begin.push_back(store->begin.back() + cam.shape()[0]);
  }
  if (store->begin.back() != n) {
    return base::InvalidArgumentError(path + ": the " + std::to_string(store->files.size()) +
                                      " prediction files hold " + std::to_string(store->begin.back()) +
                                      " samples in total, the dataset '" + spec.dataset_npz + "' has " +
                                      std::to_string(n));
  }
  // Load (and so validate) the first file now: wrong vertex counts and missing keys fail at Open.
  POSEWATCH_ASSIGN_OR_RETURN(std::shared_ptr<const PredictionChunk> first,
                             LoadChunk(store->files[0], store->begin[1], store->num_vertices, store->model_num_betas,
                                       store->source));
  if (store->files.size() == 1) {
    store->pinned = std::move(first);
  } else {
    store->capacity = static_cast<size_t>(std::max(4, 2 * base::NumThreads() + 2));
    store->cache.emplace_front(0, std::move(first));
  }
  *out = std::move(store);
  return Status::Ok();
}

namespace {

// Loads a body model ("builtin" shares the static built-in one) and adds the regressor file as "h36m".
StatusOr<std::shared_ptr<const body::BodyModel>> LoadModel(const std::string& path, const std::string& regressor) {
  if (path.empty() || body::BodyModel::IsBuiltinName(path)) {
    if (regressor.empty()) return body::BodyModel::LoadShared("builtin");
    auto model = std::make_shared<body::BodyModel>(body::BodyModel::Builtin());
    POSEWATCH_RETURN_IF_ERROR(model->LoadRegressorNpy("h36m", regressor));
    return std::shared_ptr<const body::BodyModel>(std::move(model));
  }
  POSEWATCH_ASSIGN_OR_RETURN(body::BodyModel loaded, body::BodyModel::LoadNpz(path));
  auto model = std::make_shared<body::BodyModel>(std::move(loaded));
  if (!regressor.empty()) POSEWATCH_RETURN_IF_ERROR(model->LoadRegressorNpy("h36m", regressor));
  return std::shared_ptr<const body::BodyModel>(std::move(model));
}

}  // namespace

StatusOr<DatasetSpec> LoadDatasetSpec(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return base::NotFoundError(path + ": no such file or directory");
  if (fs::is_directory(path, ec)) return SpecFromDirectory(path);
  if (EndsWith(path, ".npz")) return SpecFromNpz(path);
  return SpecFromJson(path);
}

StatusOr<Dataset> Dataset::Open(const std::string& dir_or_json) { return Open(dir_or_json, DatasetOverrides{}); }

StatusOr<Dataset> Dataset::Open(const std::string& dir_or_json, const DatasetOverrides& overrides) {
  POSEWATCH_ASSIGN_OR_RETURN(DatasetSpec spec, LoadDatasetSpec(dir_or_json));
  POSEWATCH_RETURN_IF_ERROR(overrides.ApplyTo(&spec));
  return Open(spec);
}

namespace {

// The per-sample keys of a dataset.npz, each read with its shape checked against the N of `imgname`.
struct SampleArrays {
  // Required keys.
  std::vector<std::string> imgname;
  io::Array<double> center, scale;
  // Optional keys (GraphCMR/SPIN layout, conventions §1).
  bool has_s = false, has_part = false, has_pose = false, has_shape = false, has_flag = false;
  io::Array<float> s_arr, part_arr, pose_arr, shape_arr;
  io::Array<double> flag_arr;
  std::vector<std::string> maskname, partname, gender, failure;
  bool has_seq = false, has_frame = false;
  io::Array<int64_t> seq, frame;
  std::map<std::string, std::vector<double>> hidden;  // difficulty_<name> keys, by <name>

  int64_t num_samples() const { return static_cast<int64_t>(imgname.size()); }
  int64_t num_betas() const { return has_shape ? shape_arr.dim(1) : 0; }
};

Status ReadRequiredKeys(const io::NpzReader& npz, SampleArrays* a) {
  POSEWATCH_ASSIGN_OR_RETURN(a->imgname, npz.GetStrings("imgname", {-1}));
  const int64_t n = a->num_samples();
  POSEWATCH_ASSIGN_OR_RETURN(a->center, npz.GetFloat64("center", {n, 2}));  // int64 in some files
  POSEWATCH_ASSIGN_OR_RETURN(a->scale, npz.GetFloat64("scale", {n}));
  return Status::Ok();
}

Status ReadOptionalArrays(const io::NpzReader& npz, const std::string& path, SampleArrays* a) {
  const int64_t n = a->num_samples();
  POSEWATCH_RETURN_IF_ERROR(ReadOptional(npz, "S", {n, 24, 4}, &a->has_s, &a->s_arr));
  POSEWATCH_RETURN_IF_ERROR(ReadOptional(npz, "part", {n, 24, 3}, &a->has_part, &a->part_arr));
  POSEWATCH_RETURN_IF_ERROR(ReadOptional(npz, "pose", {n, 72}, &a->has_pose, &a->pose_arr));
  POSEWATCH_RETURN_IF_ERROR(ReadOptional(npz, "shape", {n, -1}, &a->has_shape, &a->shape_arr));
  POSEWATCH_RETURN_IF_ERROR(ReadOptional(npz, "has_smpl", {n}, &a->has_flag, &a->flag_arr));
  if (a->has_pose != a->has_shape) {
    return base::InvalidArgumentError(path + ": keys 'pose' and 'shape' must come together; found only '" +
                                      std::string(a->has_pose ? "pose" : "shape") + "'");
  }
  return Status::Ok();
}

Status ReadOptionalLabels(const io::NpzReader& npz, SampleArrays* a) {
  const int64_t n = a->num_samples();
  if (npz.Has("maskname")) { POSEWATCH_ASSIGN_OR_RETURN(a->maskname, npz.GetStrings("maskname", {n})); }
  if (npz.Has("partname")) { POSEWATCH_ASSIGN_OR_RETURN(a->partname, npz.GetStrings("partname", {n})); }
  if (npz.Has("gender")) { POSEWATCH_ASSIGN_OR_RETURN(a->gender, npz.GetStrings("gender", {n})); }
  if (npz.Has("failure_mode")) { POSEWATCH_ASSIGN_OR_RETURN(a->failure, npz.GetStrings("failure_mode", {n})); }
  a->has_seq = npz.Has("seq_id");
  a->has_frame = npz.Has("frame");
  if (a->has_seq) { POSEWATCH_ASSIGN_OR_RETURN(a->seq, npz.GetInt64("seq_id", {n})); }
  if (a->has_frame) { POSEWATCH_ASSIGN_OR_RETURN(a->frame, npz.GetInt64("frame", {n})); }
  for (const std::string& key : npz.keys()) {
    if (key.rfind("difficulty_", 0) == 0) {
      POSEWATCH_ASSIGN_OR_RETURN(io::Array<double> f, npz.GetFloat64(key, {n}));
      a->hidden[key.substr(11)] = std::move(f.data);
    }
  }
  return Status::Ok();
}

StatusOr<SampleArrays> ReadSampleArrays(const io::NpzReader& npz, const std::string& path) {
  SampleArrays a;
  POSEWATCH_RETURN_IF_ERROR(ReadRequiredKeys(npz, &a));
  POSEWATCH_RETURN_IF_ERROR(ReadOptionalArrays(npz, path, &a));
  POSEWATCH_RETURN_IF_ERROR(ReadOptionalLabels(npz, &a));
  return a;
}

// The samples of the arrays, moving their strings out.
std::vector<Sample> MakeSamples(SampleArrays& a) {
  const int64_t n = a.num_samples(), k_betas = a.num_betas();
  std::vector<Sample> samples(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    Sample& s = samples[static_cast<size_t>(i)];
    const size_t u = static_cast<size_t>(i);
    s.index = i;
    s.imgname = std::move(a.imgname[u]);
    s.crop.center_px = Eigen::Vector2d(a.center.data[2 * u], a.center.data[2 * u + 1]);
    s.crop.scale = a.scale.data[u];
    if (a.has_s) {
      s.has_joints3d = true;
      std::copy_n(a.s_arr.data.data() + i * 96, 96, s.joints3d.data());
    }
    if (a.has_part) {
      s.has_joints2d = true;
      std::copy_n(a.part_arr.data.data() + i * 72, 72, s.joints2d.data());
    }
    if (a.has_pose) {
      s.has_smpl = a.has_flag ? a.flag_arr.data[u] != 0 : true;
      std::copy_n(a.pose_arr.data.data() + i * 72, 72, s.pose.data());
      s.betas.assign(a.shape_arr.data.begin() + i * k_betas, a.shape_arr.data.begin() + (i + 1) * k_betas);
    }
    if (!a.maskname.empty()) s.maskname = std::move(a.maskname[u]);
    if (!a.partname.empty()) s.partname = std::move(a.partname[u]);
    if (!a.gender.empty()) s.gender = std::move(a.gender[u]);
    if (a.has_seq) s.seq_id = a.seq.data[u];
    if (a.has_frame) s.frame = a.frame.data[u];
  }
  return samples;
}

// Loads a gendered body model when its path is set; it must match the main model's vertices and hold the
// dataset's betas (k_betas, 0 without 'shape').
Status LoadGenderedModel(const DatasetSpec& spec, const std::string& p, const char* which, int num_vertices,
                         int64_t k_betas, std::shared_ptr<const body::BodyModel>* out) {
  if (p.empty()) return Status::Ok();
  POSEWATCH_ASSIGN_OR_RETURN(*out, LoadModel(p, spec.regressor));
  if ((*out)->num_vertices() != num_vertices) {
    return base::InvalidArgumentError(p + ": the " + std::string(which) + " body model has " +
                                      std::to_string((*out)->num_vertices()) + " vertices, the body model '" +
                                      spec.body_model + "' has " + std::to_string(num_vertices));
  }
  if (k_betas > (*out)->num_betas()) {
    return base::InvalidArgumentError(spec.dataset_npz + ": key 'shape' has " + std::to_string(k_betas) +
                                      " betas, the " + which + " body model '" + p + "' has only " +
                                      std::to_string((*out)->num_betas()));
  }
  return Status::Ok();
}

}  // namespace

StatusOr<Dataset> Dataset::Open(const DatasetSpec& spec_in) {
  Dataset ds;
  ds.spec_ = spec_in;
  const std::string& path = ds.spec_.dataset_npz;
  POSEWATCH_ASSIGN_OR_RETURN(io::NpzReader npz, io::NpzReader::Open(path));
  POSEWATCH_ASSIGN_OR_RETURN(SampleArrays arrays, ReadSampleArrays(npz, path));
  const int64_t n = arrays.num_samples();
  const int64_t k_betas = arrays.has_pose ? arrays.num_betas() : 0;  // the betas the body models must hold
  ds.hidden_ = std::move(arrays.hidden);
  ds.failure_modes_ = std::move(arrays.failure);
  ds.samples_ = MakeSamples(arrays);

  // Body models (+ optional regressor override, applied to every model so GT joints can come from GT meshes).
  POSEWATCH_ASSIGN_OR_RETURN(ds.body_model_, LoadModel(ds.spec_.body_model, ds.spec_.regressor));
  const int v = ds.body_model_->num_vertices();
  POSEWATCH_RETURN_IF_ERROR(LoadGenderedModel(ds.spec_, ds.spec_.body_model_male, "male", v, k_betas, &ds.male_model_));
  POSEWATCH_RETURN_IF_ERROR(
      LoadGenderedModel(ds.spec_, ds.spec_.body_model_female, "female", v, k_betas, &ds.female_model_));
  if (k_betas > ds.body_model_->num_betas()) {
    return base::InvalidArgumentError(path + ": key 'shape' has " + std::to_string(k_betas) +
                                      " betas, the body model '" + ds.spec_.body_model + "' has only " +
                                      std::to_string(ds.body_model_->num_betas()));
  }

  if (!ds.spec_.predictions.empty()) {
    std::shared_ptr<PredictionStore> store;
    POSEWATCH_RETURN_IF_ERROR(PredictionLoader::Load(ds.spec_, n, *ds.body_model_, &store));
    ds.predictions_ = store;
  }
  return ds;
}

const body::BodyModel& Dataset::ground_truth_model(const Sample& sample) const {
  if (sample.gender == "m" && male_model_) return *male_model_;
  if (sample.gender == "f" && female_model_) return *female_model_;
  return *body_model_;
}

bool Dataset::has_predictions() const { return predictions_ != nullptr; }

StatusOr<int64_t> Dataset::NumPredictionFeatures() const {
  if (!predictions_ || predictions_->files.empty()) return int64_t{0};
  POSEWATCH_ASSIGN_OR_RETURN(std::shared_ptr<const PredictionChunk> chunk, predictions_->Chunk(0));
  return chunk->num_features;
}

MeshSource Dataset::mesh_source() const { return predictions_ ? predictions_->source : MeshSource::kAuto; }

int64_t Dataset::num_prediction_files() const {
  return predictions_ ? static_cast<int64_t>(predictions_->files.size()) : 0;
}

StatusOr<Prediction> Dataset::prediction(int64_t i) const {
  if (!predictions_) return base::FailedPreconditionError(spec_.dataset_npz + ": dataset has no predictions file");
  if (i < 0 || i >= size()) {
    return base::OutOfRangeError("sample " + std::to_string(i) + " out of range [0," + std::to_string(size()) + ")");
  }
  const PredictionStore& p = *predictions_;
  const size_t f = static_cast<size_t>(std::upper_bound(p.begin.begin(), p.begin.end(), i) - p.begin.begin()) - 1;
  POSEWATCH_ASSIGN_OR_RETURN(std::shared_ptr<const PredictionChunk> chunk, p.Chunk(f));
  const int64_t r = i - p.begin[f];
  Prediction out;
  const float* c = chunk->camera.data() + 3 * r;
  out.camera.s = c[0];
  out.camera.tx = c[1];
  out.camera.ty = c[2];
  if (!chunk->rotmat.empty()) {
    body::RotationSet rot;
    const float* m = chunk->rotmat.data() + r * 216;
    for (int j = 0; j < 24; ++j) {
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) rot[static_cast<size_t>(j)](a, b) = m[(j * 3 + a) * 3 + b];
    }
    out.rotmat = rot;
  } else if (!chunk->pose.empty()) {
    out.rotmat = body::PoseToRotations(chunk->pose.data() + 72 * r);
  }
  if (!chunk->betas.empty()) {
    out.betas = std::vector<float>(chunk->betas.begin() + r * chunk->num_betas,
                                   chunk->betas.begin() + (r + 1) * chunk->num_betas);
  }
  if (!chunk->features.empty()) {
    out.features = std::vector<float>(chunk->features.begin() + r * chunk->num_features,
                                      chunk->features.begin() + (r + 1) * chunk->num_features);
  }
  if (!chunk->vertices.empty()) {
    out.vertices =
        Eigen::Map<const geometry::Points3f>(chunk->vertices.data() + r * p.num_vertices * 3, p.num_vertices, 3);
  } else {
    body::BodyOutput bo;
    Status st = body_model_->Forward(*out.rotmat, out.betas->data(), static_cast<int>(out.betas->size()), &bo);
    if (!st.ok()) {
      return base::InvalidArgumentError(p.files[f] + ": sample " + std::to_string(i) +
                                        ": cannot evaluate the body model at the predicted parameters: " +
                                        st.message());
    }
    out.vertices = std::move(bo.vertices);
  }
  return out;
}

namespace {

StatusOr<cv::Mat> ReadPng(const std::string& path, int flags, const char* what, const char* key) {
  if (!base::PathExists(path)) {  // checked first: OpenCV would also log a warning of its own
    return base::NotFoundError(path + ": " + what + " listed in '" + key + "' does not exist");
  }
  cv::Mat img;
  try {
    img = cv::imread(path, flags);
  } catch (const cv::Exception& e) {
    return base::DataLossError(path + ": cannot decode " + what + ": " + e.what());
  }
  if (img.empty()) return base::DataLossError(path + ": cannot decode " + what);
  return img;
}

Status CheckListed(const std::vector<Sample>& samples, const std::string& root, const std::string& npz,
                   std::string Sample::*field, const char* key, const char* what) {
  int64_t missing = 0, listed = 0;
  std::string first;
  for (const Sample& s : samples) {
    const std::string& rel = s.*field;
    if (rel.empty()) continue;
    ++listed;
    const std::string p = Join(root, rel);
    if (!base::PathExists(p)) {
      if (missing == 0) first = p;
      ++missing;
    }
  }
  if (missing > 0) {
    return base::NotFoundError(npz + ": " + std::to_string(missing) + " of " + std::to_string(listed) + " " + what +
                               " listed in '" + key + "' are missing under '" + root + "'; first missing: " + first);
  }
  return Status::Ok();
}

}  // namespace

StatusOr<cv::Mat> Dataset::LoadImage(int64_t i) const {
  return ReadPng(Join(spec_.image_root, sample(i).imgname), cv::IMREAD_COLOR, "image", "imgname");
}

StatusOr<cv::Mat> Dataset::LoadMask(int64_t i) const {
  const Sample& s = sample(i);
  if (s.maskname.empty()) {
    return base::NotFoundError(spec_.dataset_npz + ": sample " + std::to_string(i) + " has no mask ('maskname')");
  }
  const std::string path = Join(spec_.mask_root, s.maskname);
  POSEWATCH_ASSIGN_OR_RETURN(cv::Mat mask, ReadPng(path, cv::IMREAD_GRAYSCALE, "mask", "maskname"));
  // A mask of another size than its image would be compared on its own grid: silently wrong IoUs. The image's
  // size comes from its header (microseconds); without the image file, or in a format other than PNG/JPEG,
  // there is nothing cheap to compare with and the mask is taken as it is.
  const std::string image = Join(spec_.image_root, s.imgname);
  if (!s.imgname.empty() && base::PathExists(image)) {
    base::StatusOr<io::ImageSize> size = io::ReadImageSize(image);
    if (size.ok() && (size->width != mask.cols || size->height != mask.rows)) {
      return base::InvalidArgumentError(path + ": mask is " + std::to_string(mask.cols) + "x" +
                                        std::to_string(mask.rows) + ", expected the size of its image " + image +
                                        ", " + std::to_string(size->width) + "x" + std::to_string(size->height));
    }
    if (!size.ok() && size.status().code() != base::StatusCode::kUnimplemented) return size.status();
  }
  return mask;
}

StatusOr<cv::Mat> Dataset::LoadPartMask(int64_t i) const {
  const Sample& s = sample(i);
  if (s.partname.empty()) {
    return base::NotFoundError(spec_.dataset_npz + ": sample " + std::to_string(i) +
                               " has no part labels ('partname')");
  }
  return ReadPng(Join(spec_.mask_root, s.partname), cv::IMREAD_GRAYSCALE, "part labels", "partname");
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
  return CheckListed(samples_, spec_.image_root, spec_.dataset_npz, &Sample::imgname, "imgname", "images");
}

Status Dataset::CheckMasksExist() const {
  return CheckListed(samples_, spec_.mask_root, spec_.dataset_npz, &Sample::maskname, "maskname", "masks");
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
