// python/src/data.cc — posewatch.losses (per sample) and posewatch.Dataset (a split with predictions).
#include <cstring>
#include <mutex>

#include "common.h"
#include "data_handles.h"
#include "posewatch/base/threads.h"
#include "posewatch/data/true_losses.h"

namespace posewatch::python {
namespace {

constexpr const char* kOverrideKeys[] = {"name",           "predictions",       "image_root", "mask_root", "body_model",
                                         "body_model_male", "body_model_female", "regressor",  "mesh"};

std::string PathArg(const py::handle& obj, const char* name) {
  try {
    return py::str(py::module_::import("os").attr("fspath")(obj)).cast<std::string>();
  } catch (py::error_already_set&) {
    ThrowInvalidArgument(std::string(name) + ": expected a path (str or os.PathLike), found " + Describe(obj));
  }
}

data::DatasetOverrides OverridesArg(const py::kwargs& kwargs) {
  data::DatasetOverrides o;
  std::string* fields[] = {&o.name,      &o.predictions,     &o.image_root,        &o.mask_root, &o.body_model,
                           &o.body_model_male, &o.body_model_female, &o.regressor, &o.mesh};
  for (const auto& item : kwargs) {
    const std::string key = item.first.cast<std::string>();
    bool known = false;
    for (size_t k = 0; k < std::size(kOverrideKeys); ++k) {
      if (key == kOverrideKeys[k]) {
        *fields[k] = PathArg(item.second, kOverrideKeys[k]);
        known = true;
      }
    }
    if (!known) {
      std::string accepted;
      for (const char* k : kOverrideKeys) accepted += (accepted.empty() ? "" : ", ") + std::string(k);
      throw py::type_error("Dataset.open() got an unexpected keyword argument '" + key + "' (accepted: " + accepted +
                           ")");
    }
  }
  return o;
}

int64_t IndexArg(const DatasetHandle& self, int64_t i) {
  const int64_t n = self.dataset->size();
  if (i < 0) i += n;
  if (i < 0 || i >= n) throw py::index_error("sample index " + std::to_string(i) + " out of range [0, " +
                                             std::to_string(n) + ")");
  return i;
}

py::dict SampleDict(const data::Sample& s) {
  py::dict d;
  d["index"] = s.index;
  d["imgname"] = s.imgname;
  d["center"] = py::array_t<double>({2}, s.crop.center_px.data());
  d["scale"] = s.crop.scale;
  d["joints3d"] = s.has_joints3d ? py::object(py::array_t<float>({24, 4}, s.joints3d.data())) : py::object(py::none());
  d["joints2d"] = s.has_joints2d ? py::object(py::array_t<float>({24, 3}, s.joints2d.data())) : py::object(py::none());
  d["pose"] = s.has_smpl ? py::object(py::array_t<float>({72}, s.pose.data())) : py::object(py::none());
  d["betas"] = s.has_smpl ? py::object(py::array_t<float>({static_cast<py::ssize_t>(s.betas.size())}, s.betas.data()))
                          : py::object(py::none());
  d["maskname"] = s.maskname;
  d["partname"] = s.partname;
  d["gender"] = s.gender;
  d["seq_id"] = s.seq_id;
  d["frame"] = s.frame;
  return d;
}

py::dict PredictionDict(const data::Prediction& p) {
  py::dict d;
  d["vertices"] = OwningArray(geometry::Points3f(p.vertices), {p.vertices.rows(), 3});
  d["camera"] = py::array_t<double>({3}, std::array<double, 3>{p.camera.s, p.camera.tx, p.camera.ty}.data());
  if (p.rotmat) {
    py::array_t<float> r({24, 3, 3});
    for (int j = 0; j < 24; ++j) {
      for (int e = 0; e < 9; ++e) r.mutable_data()[j * 9 + e] = (*p.rotmat)[static_cast<size_t>(j)](e / 3, e % 3);
    }
    d["rotmat"] = r;
  } else {
    d["rotmat"] = py::none();
  }
  d["betas"] = p.betas ? py::object(py::array_t<float>({static_cast<py::ssize_t>(p.betas->size())}, p.betas->data()))
                       : py::object(py::none());
  return d;
}

/// losses(): the four true losses of one sample or of a batch (the leading dimension of pred_vertices).
py::object Losses(const py::handle& pred_vertices, const py::handle& pred_camera, const py::handle& center,
                  const py::handle& scale, const py::handle& gt_joints, const py::handle& gt_pose,
                  const py::handle& gt_betas, const py::handle& has_smpl, const py::handle& gt_mask,
                  const py::handle& body_model, const std::string& regressor, int threads) {
  std::shared_ptr<const body::BodyModel> model = BodyModelArg(body_model);
  const int64_t V = model->num_vertices();
  py::array pv = AsArray(pred_vertices, "pred_vertices");
  const bool batched = pv.ndim() == 3;
  FloatArray verts = batched ? FloatArg(pv, "pred_vertices", {-1, V, 3}, "NVC") : FloatArg(pv, "pred_vertices", {V, 3});
  const int64_t n = batched ? verts.shape(0) : 1;
  // Leading dimension of every per-sample argument: [N,...] when batched, absent otherwise.
  auto dims = [&](std::vector<int64_t> d) {
    if (batched) d.insert(d.begin(), n);
    return d;
  };
  DoubleArray cams = DoubleArg(pred_camera, "pred_camera", dims({3}));
  DoubleArray centers = DoubleArg(center, "center", dims({2}));
  DoubleArray scales;
  if (batched) {
    scales = DoubleArg(scale, "scale", {n});
  } else {
    scales = DoubleArray(std::vector<py::ssize_t>{1});
    scales.mutable_data()[0] = CropArg(center, scale).scale;
  }
  // Default-constructed arrays are empty arrays, not null handles: test the arguments, not the arrays.
  FloatArray joints, pose, betas;
  Int64Array smpl_flags;
  if (!gt_joints.is_none()) joints = FloatArg(gt_joints, "gt_joints", dims({24, 4}));
  if (!gt_pose.is_none()) pose = FloatArg(gt_pose, "gt_pose", dims({72}));
  if (!gt_betas.is_none()) {
    if (gt_pose.is_none()) ThrowInvalidArgument("gt_betas: given without gt_pose (SMPL ground truth needs both)");
    betas = FloatArg(gt_betas, "gt_betas", dims({-1}), batched ? "NB" : "B");
  }
  if (!has_smpl.is_none()) {
    py::array a = AsArray(has_smpl, "has_smpl");
    if (a.dtype().kind() == 'b') a = a.attr("astype")("int64");
    smpl_flags = IntArg(a, "has_smpl", dims({}));
  }
  // GT masks: None, one [H,W] uint8 (unbatched), a [N,H,W] array or a sequence of N arrays / None.
  std::vector<cv::Mat> masks(static_cast<size_t>(n));
  py::list keep;
  if (!gt_mask.is_none()) {
    py::sequence items;
    if (batched) {
      if (py::isinstance<py::array>(gt_mask) || !py::isinstance<py::sequence>(gt_mask)) {
        py::array a = AsArray(gt_mask, "gt_mask");
        if (a.ndim() != 3 || a.shape(0) != n) {
          ThrowInvalidArgument("gt_mask: expected a uint8 array of shape [" + std::to_string(n) +
                               ",H,W] or a sequence of " + std::to_string(n) + " masks / None, found " + Describe(a));
        }
        items = py::list(a);
      } else {
        items = py::reinterpret_borrow<py::sequence>(gt_mask);
        if (static_cast<int64_t>(py::len(items)) != n) {
          ThrowInvalidArgument("gt_mask: expected " + std::to_string(n) + " masks (one per sample, None = no mask), "
                               "found " + std::to_string(py::len(items)));
        }
      }
    } else {
      py::list one;
      one.append(gt_mask);
      items = one;
    }
    for (int64_t i = 0; i < n; ++i) {
      py::object item = items[static_cast<size_t>(i)];
      if (item.is_none()) continue;
      const std::string name = batched ? "gt_mask[" + std::to_string(i) + "]" : "gt_mask";
      py::array k;
      cv::Mat m = ImageArg(item, name.c_str(), &k);
      if (m.channels() != 1) ThrowInvalidArgument(name + ": expected a [H,W] uint8 mask, found " + Describe(item));
      masks[static_cast<size_t>(i)] = m;
      keep.append(k);
    }
  }
  std::vector<data::Sample> samples(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    data::Sample& s = samples[static_cast<size_t>(i)];
    s.index = i;
    s.crop.center_px = Eigen::Vector2d(centers.data()[2 * i], centers.data()[2 * i + 1]);
    s.crop.scale = scales.data()[i];
    if (!gt_joints.is_none()) {
      s.has_joints3d = true;
      std::memcpy(s.joints3d.data(), joints.data() + i * 96, sizeof(float) * 96);
    }
    if (!gt_pose.is_none() && (has_smpl.is_none() || smpl_flags.data()[i] != 0)) {
      s.has_smpl = true;
      std::memcpy(s.pose.data(), pose.data() + i * 72, sizeof(float) * 72);
      if (!gt_betas.is_none()) {
        const int64_t k = betas.shape(batched ? 1 : 0);
        s.betas.assign(betas.data() + i * k, betas.data() + (i + 1) * k);
      }
    }
  }
  data::LossComputer::Options options;
  options.regressor = regressor;
  std::vector<data::TrueLosses> out(static_cast<size_t>(n));
  base::Status first_error;
  {
    py::gil_scoped_release release;
    base::StatusOr<data::LossComputer> computer = data::LossComputer::Create(*model, options);
    if (!computer.ok()) {
      first_error = computer.status();
    } else {
      std::mutex error_mutex;
      base::ParallelFor(
          n,
          [&](int64_t i) {
            geometry::Points3f v = Eigen::Map<const geometry::Points3f>(verts.data() + i * V * 3, V, 3);
            const double* c = cams.data() + 3 * i;
            base::StatusOr<data::TrueLosses> l = computer->Compute(samples[static_cast<size_t>(i)], v,
                                                                   {c[0], c[1], c[2]}, masks[static_cast<size_t>(i)]);
            if (l.ok()) {
              out[static_cast<size_t>(i)] = *l;
            } else {
              std::lock_guard<std::mutex> lock(error_mutex);
              if (first_error.ok()) first_error = batched ? l.status().WithContext("sample " + std::to_string(i)) : l.status();
            }
          },
          threads);
    }
  }
  ThrowIfError(first_error);
  py::dict result;
  const std::pair<const char*, double data::TrueLosses::*> fields[] = {{"mask_iou", &data::TrueLosses::mask_iou},
                                                                       {"mpjpe_mm", &data::TrueLosses::mpjpe_mm},
                                                                       {"rec_mm", &data::TrueLosses::rec_mm},
                                                                       {"shape_mm", &data::TrueLosses::shape_mm}};
  for (const auto& [name, field] : fields) {
    if (!batched) {
      result[name] = out[0].*field;
      continue;
    }
    std::vector<double> column(static_cast<size_t>(n));
    for (int64_t i = 0; i < n; ++i) column[static_cast<size_t>(i)] = out[static_cast<size_t>(i)].*field;
    result[name] = OwningVector(std::move(column));
  }
  return std::move(result);
}

py::dict DatasetLosses(const DatasetHandle& self, int threads) {
  data::DatasetLossOptions options;
  options.threads = threads;
  base::StatusOr<data::DatasetLosses> losses = [&] {
    py::gil_scoped_release release;
    return data::ComputeDatasetLosses(*self.dataset, options);
  }();
  const data::DatasetLosses l = ValueOrThrow(std::move(losses));
  const size_t n = l.per_sample.size();
  std::vector<int64_t> index(n);
  std::vector<double> iou(n), mpjpe(n), rec(n), shape(n);
  for (size_t i = 0; i < n; ++i) {
    index[i] = static_cast<int64_t>(i);
    iou[i] = l.per_sample[i].mask_iou;
    mpjpe[i] = l.per_sample[i].mpjpe_mm;
    rec[i] = l.per_sample[i].rec_mm;
    shape[i] = l.per_sample[i].shape_mm;
  }
  py::dict d;
  d["index"] = OwningVector(std::move(index));
  d["mask_iou"] = OwningVector(std::move(iou));
  d["mpjpe_mm"] = OwningVector(std::move(mpjpe));
  d["rec_mm"] = OwningVector(std::move(rec));
  d["shape_mm"] = OwningVector(std::move(shape));
  return d;
}

}  // namespace

DatasetHandle OpenDataset(const py::handle& path, const py::kwargs& kwargs) {
  DatasetHandle h;
  h.path = PathArg(path, "path");
  h.overrides = OverridesArg(kwargs);
  base::StatusOr<data::Dataset> ds = [&] {
    py::gil_scoped_release release;
    return data::Dataset::Open(h.path, h.overrides);
  }();
  h.dataset = std::make_shared<const data::Dataset>(ValueOrThrow(std::move(ds)));
  return h;
}

void DeclareData(py::module_& m) {
  py::class_<DatasetHandle>(m, "Dataset", R"doc(
A dataset split with the estimator's predictions (posewatch/data/dataset.h): a synthetic split directory, a
posewatch.json or a GraphCMR/SPIN dataset .npz — what `--data` takes on the command line.

    ds = posewatch.Dataset.open("out/demo/studio")
    ds = posewatch.Dataset.open("h36m_valid_protocol2.npz", predictions="graphcmr_h36m.npz",
                                body_model="SMPL_NEUTRAL.npz", regressor="J_regressor_h36m.npy")
    cols = ds.losses()          # {'index', 'mask_iou', 'mpjpe_mm', 'rec_mm', 'shape_mm'}: [N] arrays
)doc");
}

void DefineData(py::module_& m) {
  m.def("losses", &Losses, py::arg("pred_vertices"), py::arg("pred_camera"), py::arg("center"), py::arg("scale"),
        py::kw_only(), py::arg("gt_joints") = py::none(), py::arg("gt_pose") = py::none(),
        py::arg("gt_betas") = py::none(), py::arg("has_smpl") = py::none(), py::arg("gt_mask") = py::none(),
        py::arg("body_model") = py::none(), py::arg("regressor") = "h36m", py::arg("threads") = 0,
        R"doc(The four true losses of estimator outputs, GraphCMR's definitions (data/true_losses.h).

One sample: pred_vertices [V,3], pred_camera [3], center [2], scale (float), gt_joints [24,4] (dataset key `S`:
X, Y, Z metres pelvis-centred, confidence), gt_pose [72] + gt_betas [B] (SMPL ground truth), gt_mask [H,W]
uint8 (original-image silhouette, nonzero = person) -> dict of floats. A batch: the same with a leading N
(gt_mask: [N,H,W] or a sequence of N masks / None; has_smpl: [N] flags) -> dict of [N] float64 arrays.
Keys: mask_iou, mpjpe_mm, rec_mm, shape_mm; NaN where the ground truth is missing. body_model: None (built-in),
a BodyModel or a path; regressor: the model's H36M-17 regressor name. The GIL is released.)doc");

  auto cls = py::reinterpret_borrow<py::class_<DatasetHandle>>(m.attr("Dataset"));
  cls.def_static("open", &OpenDataset, py::arg("path"),
                 "Opens a split directory, a posewatch.json or a dataset .npz; keyword overrides as the CLI's flags: "
                 "name, predictions, image_root, mask_root, body_model, body_model_male, body_model_female, "
                 "regressor, mesh. Raises NotFoundError / InvalidArgumentError / StatusError with the CLI's "
                 "messages.")
      .def("__len__", [](const DatasetHandle& s) { return s.dataset->size(); })
      .def_property_readonly("name", [](const DatasetHandle& s) { return s.dataset->spec().name; })
      .def_property_readonly("path", [](const DatasetHandle& s) { return s.path; }, "The path it was opened from.")
      .def_property_readonly("has_predictions", [](const DatasetHandle& s) { return s.dataset->has_predictions(); })
      .def_property_readonly("mesh_source",
                             [](const DatasetHandle& s) { return std::string(data::ToString(s.dataset->mesh_source())); })
      .def_property_readonly("body_model", [](const DatasetHandle& s) { return BodyModelHandle{s.dataset->body_model_ptr()}; })
      .def_property_readonly(
          "spec",
          [](const DatasetHandle& s) {
            const data::DatasetSpec& sp = s.dataset->spec();
            py::dict d;
            d["name"] = sp.name;
            d["dataset"] = sp.dataset_npz;
            d["predictions"] = sp.predictions;
            d["image_root"] = sp.image_root;
            d["mask_root"] = sp.mask_root;
            d["body_model"] = sp.body_model;
            d["regressor"] = sp.regressor;
            d["mesh"] = std::string(data::ToString(sp.mesh));
            d["in_distribution"] = sp.in_distribution;
            d["synthetic"] = sp.synthetic;
            d["domain"] = sp.domain;
            return d;
          },
          "The resolved description (paths, body model, mesh source, in_distribution, domain).")
      .def("sample", [](const DatasetHandle& s, int64_t i) { return SampleDict(s.dataset->sample(IndexArg(s, i))); },
           py::arg("i"), "Ground truth of sample i as a dict (None where the dataset lacks it).")
      .def(
          "prediction",
          [](const DatasetHandle& s, int64_t i) {
            i = IndexArg(s, i);
            base::StatusOr<data::Prediction> p = [&] {
              py::gil_scoped_release release;
              return s.dataset->prediction(i);
            }();
            return PredictionDict(ValueOrThrow(std::move(p)));
          },
          py::arg("i"), "The estimator's output for sample i: vertices [V,3], camera [3], rotmat [24,3,3], betas [B].")
      .def(
          "image",
          [](const DatasetHandle& s, int64_t i) {
            i = IndexArg(s, i);
            base::StatusOr<cv::Mat> img = [&] {
              py::gil_scoped_release release;
              return s.dataset->LoadImage(i);
            }();
            return MatToArray(ValueOrThrow(std::move(img)));
          },
          py::arg("i"), "The full image of sample i, [H,W,3] uint8 BGR (as cv2.imread gives it).")
      .def(
          "mask",
          [](const DatasetHandle& s, int64_t i) {
            i = IndexArg(s, i);
            base::StatusOr<cv::Mat> img = [&] {
              py::gil_scoped_release release;
              return s.dataset->LoadMask(i);
            }();
            return MatToArray(ValueOrThrow(std::move(img)));
          },
          py::arg("i"), "The ground-truth silhouette of sample i at original resolution, [H,W] uint8.")
      .def("sequence_order", [](const DatasetHandle& s) { return OwningVector(s.dataset->SequenceOrder()); },
           "Sample indices sorted by (seq_id, frame, index): the order a stream delivers them.")
      .def(
          "split",
          [](const DatasetHandle& s, double train_fraction, double validation_fraction) {
            data::SplitOptions o;
            o.train_fraction = train_fraction;
            o.validation_fraction = validation_fraction;
            ThrowIfError(o.Validate());
            py::list out;
            for (data::Split sp : data::SplitBySequence(*s.dataset, o)) out.append(std::string(data::ToString(sp)));
            return py::module_::import("numpy").attr("array")(out);
          },
          py::arg("train_fraction") = 0.5, py::arg("validation_fraction") = 0.1,
          "The paper's split by sequence (50 / 10 / 40 %): one of 'train', 'val', 'test' per sample.")
      .def_property_readonly(
          "hidden_factors",
          [](const DatasetHandle& s) {
            py::dict d;
            for (const auto& [name, values] : s.dataset->hidden_factors()) d[py::str(name)] = OwningVector(std::vector<double>(values));
            return d;
          },
          "Hidden difficulty factors of a synthetic split (name -> [N]); empty for real data.")
      .def_property_readonly("failure_modes", [](const DatasetHandle& s) { return s.dataset->failure_modes(); })
      .def("losses", &DatasetLosses, py::arg("threads") = 0,
           "The true losses of every sample (what `posewatch losses` writes): a dict of [N] arrays 'index', "
           "'mask_iou', 'mpjpe_mm', 'rec_mm', 'shape_mm' (NaN = no ground truth). The GIL is released.")
      .def("__repr__", [](const DatasetHandle& s) {
        return "<posewatch.Dataset '" + s.dataset->spec().name + "': " + std::to_string(s.dataset->size()) +
               " samples, " + (s.dataset->has_predictions() ? "with" : "without") + " predictions>";
      });
}

}  // namespace posewatch::python
