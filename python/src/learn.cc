// python/src/learn.cc — posewatch.HmrEstimator: the learned `posewatch-hmr` estimator (LibTorch builds only).
//
// The network posewatch trains and then watches (learn/hmr_estimator.h), as an ImageEstimator: (image, box) in,
// GraphCMR's outputs out — the arrays `posewatch estimate` writes (data/predictions_file.h), with the same
// names: pred_vertices, pred_camera, pred_rotmat, pred_betas, pred_pose. A request the network cannot process
// (an unusable box) is not an error: its `valid` is False, `reason` says why and its arrays are NaN, as the
// CLI's rows are. Only this file includes posewatch/learn headers that mention the estimator; none of them
// includes LibTorch.
#include <cmath>
#include <cstring>
#include <limits>

#include "common.h"
#include "posewatch/base/threads.h"
#include "posewatch/body/rotation.h"
#include "posewatch/learn/hmr_estimator.h"
#include "posewatch/learn/torch_runtime.h"

namespace posewatch::python {
namespace {

/// posewatch.HmrEstimator: immutable after creation; estimate() may run on several Python threads at once.
struct HmrEstimatorHandle {
  std::shared_ptr<const learn::HmrEstimator> estimator;
};

/// The arrays of N estimates, NaN rows for invalid ones, in the dtypes of `posewatch estimate`'s .npz.
struct EstimateArrays {
  py::array_t<float> vertices, camera, rotmat, betas, pose;
  py::array_t<bool> valid;
  py::list reasons;
  py::object features = py::none();  ///< [N,F] / [F] pred_features, when the estimator writes them
};

EstimateArrays MakeArrays(const std::vector<estimator::Estimate>& estimates, int64_t V, int64_t B,
                          bool batched) {
  const int64_t n = static_cast<int64_t>(estimates.size());
  auto shape = [&](std::vector<int64_t> tail) {
    if (batched) tail.insert(tail.begin(), n);
    return tail;
  };
  EstimateArrays a;
  a.vertices = py::array_t<float>(shape({V, 3}));
  a.camera = py::array_t<float>(shape({3}));
  a.rotmat = py::array_t<float>(shape({24, 3, 3}));
  a.betas = py::array_t<float>(shape({B}));
  a.pose = py::array_t<float>(shape({72}));
  a.valid = py::array_t<bool>(std::vector<int64_t>{n});
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  float* v = a.vertices.mutable_data();
  float* c = a.camera.mutable_data();
  float* r = a.rotmat.mutable_data();
  float* b = a.betas.mutable_data();
  float* p = a.pose.mutable_data();
  for (int64_t i = 0; i < n; ++i) {
    const estimator::Estimate& e = estimates[static_cast<size_t>(i)];
    const bool ok = e.valid && e.vertices.rows() == V && static_cast<int64_t>(e.betas.size()) >= B;
    a.valid.mutable_data()[i] = ok;
    a.reasons.append(ok ? std::string() : (e.reason.empty() ? std::string("invalid estimate") : e.reason));
    if (!ok) {
      std::fill(v + i * V * 3, v + (i + 1) * V * 3, kNaN);
      std::fill(c + i * 3, c + (i + 1) * 3, kNaN);
      std::fill(r + i * 216, r + (i + 1) * 216, kNaN);
      std::fill(b + i * B, b + (i + 1) * B, kNaN);
      std::fill(p + i * 72, p + (i + 1) * 72, kNaN);
      continue;
    }
    std::memcpy(v + i * V * 3, e.vertices.data(), sizeof(float) * static_cast<size_t>(V * 3));
    c[i * 3 + 0] = static_cast<float>(e.camera.s);
    c[i * 3 + 1] = static_cast<float>(e.camera.tx);
    c[i * 3 + 2] = static_cast<float>(e.camera.ty);
    for (int j = 0; j < 24; ++j) {
      for (int q = 0; q < 9; ++q) r[i * 216 + j * 9 + q] = e.rotmat[static_cast<size_t>(j)](q / 3, q % 3);
    }
    std::memcpy(b + i * B, e.betas.data(), sizeof(float) * static_cast<size_t>(B));
    std::memcpy(p + i * 72, e.pose.data(), sizeof(float) * 72);
  }
  // The estimator's features (white-box probe input): F from the first valid estimate; NaN rows for the others.
  int64_t F = 0;
  for (const estimator::Estimate& e : estimates) {
    if (e.valid && !e.features.empty()) {
      F = static_cast<int64_t>(e.features.size());
      break;
    }
  }
  if (F > 0) {
    py::array_t<float> f(shape({F}));
    float* fd = f.mutable_data();
    for (int64_t i = 0; i < n; ++i) {
      const estimator::Estimate& e = estimates[static_cast<size_t>(i)];
      if (a.valid.data()[i] && static_cast<int64_t>(e.features.size()) == F) {
        std::memcpy(fd + i * F, e.features.data(), sizeof(float) * static_cast<size_t>(F));
      } else {
        std::fill(fd + i * F, fd + (i + 1) * F, kNaN);
      }
    }
    a.features = std::move(f);
  }
  return a;
}

py::dict ToDict(EstimateArrays&& a, bool batched) {
  py::dict d;
  d["pred_vertices"] = std::move(a.vertices);
  d["pred_camera"] = std::move(a.camera);
  d["pred_rotmat"] = std::move(a.rotmat);
  d["pred_betas"] = std::move(a.betas);
  d["pred_pose"] = std::move(a.pose);
  if (!a.features.is_none()) d["pred_features"] = std::move(a.features);
  if (batched) {
    d["valid"] = std::move(a.valid);
    d["reason"] = std::move(a.reasons);
  } else {
    d["valid"] = py::bool_(a.valid.at(0));
    d["reason"] = a.reasons[0];
  }
  return d;
}

/// An [H,W,3] uint8 BGR image for the network, viewed without a copy where the rows allow it.
cv::Mat BgrImageArg(const py::handle& obj, const std::string& name, py::array* keep) {
  cv::Mat img = ImageArg(obj, name.c_str(), keep);
  if (img.channels() != 3) {
    ThrowInvalidArgument(name + ": expected a uint8 BGR image of shape [H,W,3], found " + Describe(*keep));
  }
  return img;
}

std::vector<estimator::Estimate> Run(const learn::HmrEstimator& est,
                                     const std::vector<estimator::EstimateRequest>& requests) {
  py::gil_scoped_release release;
  // EstimateBatch takes up to max_batch() requests at a time (ImageEstimator's contract); chunk as
  // data::EstimateDataset does, so a batch gives the numbers `posewatch estimate` gives.
  std::vector<estimator::Estimate> out;
  out.reserve(requests.size());
  const size_t chunk = static_cast<size_t>(std::max(1, est.max_batch()));
  for (size_t start = 0; start < requests.size(); start += chunk) {
    const size_t end = std::min(requests.size(), start + chunk);
    std::vector<estimator::EstimateRequest> part(requests.begin() + static_cast<std::ptrdiff_t>(start),
                                                 requests.begin() + static_cast<std::ptrdiff_t>(end));
    std::vector<estimator::Estimate> r = est.EstimateBatch(part);
    if (r.size() != part.size()) {
      throw StatusException(base::InternalError("HmrEstimator returned " + std::to_string(r.size()) +
                                                " estimates for " + std::to_string(part.size()) + " requests"));
    }
    for (auto& e : r) out.push_back(std::move(e));
  }
  return out;
}

py::dict Estimate(const HmrEstimatorHandle& self, const py::handle& image, const py::handle& center,
                  const py::handle& scale) {
  const learn::HmrEstimator& est = *self.estimator;
  py::array keep;
  estimator::EstimateRequest req;
  req.image = BgrImageArg(image, "image", &keep);
  req.box = CropArg(center, scale);
  std::vector<estimator::Estimate> out = Run(est, {req});
  return ToDict(MakeArrays(out, est.body_model().num_vertices(), est.info().architecture.num_betas, false), false);
}

py::dict EstimateBatch(const HmrEstimatorHandle& self, const py::handle& images, const py::handle& centers,
                       const py::handle& scales) {
  const learn::HmrEstimator& est = *self.estimator;
  py::list image_list = AsList(images);
  const int64_t n = static_cast<int64_t>(image_list.size());
  DoubleArray c = DoubleArg(centers, "centers", {n, 2});
  DoubleArray s = DoubleArg(scales, "scales", {n});
  std::vector<estimator::EstimateRequest> requests(static_cast<size_t>(n));
  std::vector<py::array> keep(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    estimator::EstimateRequest& r = requests[static_cast<size_t>(i)];
    r.image = BgrImageArg(image_list[static_cast<size_t>(i)], "images[" + std::to_string(i) + "]",
                          &keep[static_cast<size_t>(i)]);
    r.box.center_px = Eigen::Vector2d(c.data()[2 * i], c.data()[2 * i + 1]);
    r.box.scale = s.data()[i];
  }
  std::vector<estimator::Estimate> out = Run(est, requests);
  return ToDict(MakeArrays(out, est.body_model().num_vertices(), est.info().architecture.num_betas, true), true);
}

/// The mean parameters of HmrEstimator.create(): rotations [24,3,3] (default: the rest pose turned upright in
/// the camera frame, y down), betas [B] (default 0), camera [3] (default [0.9, 0, 0]).
learn::HmrMeanParameters MeanArg(const py::handle& rotmat, const py::handle& betas, const py::handle& camera,
                                 int num_betas) {
  learn::HmrMeanParameters mean;
  FloatArray r;
  if (!rotmat.is_none()) r = FloatArg(rotmat, "mean_rotmat", {24, 3, 3});
  for (int j = 0; j < 24; ++j) {
    Eigen::Matrix3f R = Eigen::Matrix3f::Identity();
    if (rotmat.is_none()) {
      if (j == 0) R = Eigen::Vector3f(1, -1, -1).asDiagonal();
    } else {
      for (int q = 0; q < 9; ++q) R(q / 3, q % 3) = r.data()[j * 9 + q];
    }
    const Eigen::Matrix<float, 6, 1> six = body::MatrixToSixD(R);
    for (int q = 0; q < 6; ++q) mean.rot6d[static_cast<size_t>(6 * j + q)] = six(q);
  }
  mean.betas.assign(static_cast<size_t>(std::max(0, num_betas)), 0.f);
  if (!betas.is_none()) {
    FloatArray b = FloatArg(betas, "mean_betas", {num_betas}, "B");
    mean.betas.assign(b.data(), b.data() + b.size());
  }
  if (!camera.is_none()) {
    FloatArray cam = FloatArg(camera, "mean_camera", {3});
    mean.camera = {cam.at(0), cam.at(1), cam.at(2)};
  }
  return mean;
}

py::dict ArchitectureDict(const learn::HmrModelInfo& info) {
  const learn::HmrArchitecture& a = info.architecture;
  py::dict d;
  d["backbone"] = std::string(learn::ToString(a.backbone));
  d["input_size"] = a.input_size;
  d["base_width"] = a.base_width;
  d["iterations"] = a.iterations;
  d["regressor_hidden"] = a.regressor_hidden;
  d["num_betas"] = a.num_betas;
  d["crop_size"] = info.crop_size;
  d["body_model"] = info.body_model;
  return d;
}

}  // namespace

void DeclareLearn(py::module_& m) {
  py::class_<HmrEstimatorHandle>(m, "HmrEstimator", R"doc(
The learned `posewatch-hmr` estimator (posewatch/learn/hmr_estimator.h): the full BGR image and a person's box in,
GraphCMR's outputs out — the arrays `posewatch estimate` writes. Immutable; safe to use from several threads.

    est = posewatch.HmrEstimator.load("out/demo/models/estimator.pt")
    out = est.estimate(image_bgr, center, scale)       # out["pred_vertices"] [V,3], out["pred_camera"] [3], ...
    batch = est.estimate_batch(images, centers, scales)  # the same keys with a leading N, valid [N], reason [N]
    v = suite.evaluate(image_bgr, center, scale, out["pred_vertices"], out["pred_camera"], out["pred_betas"], ...)
)doc");
}

void DefineLearn(py::module_& m) {
  py::reinterpret_borrow<py::class_<HmrEstimatorHandle>>(m.attr("HmrEstimator"))
      .def_static(
          "load",
          [](const py::handle& path_obj, const std::string& device, const std::string& body_model,
             const std::string& precision) {
            const std::string path = py::str(py::module_::import("os").attr("fspath")(path_obj)).cast<std::string>();
            learn::HmrEstimator::LoadOptions options;
            options.device = device;
            options.body_model = body_model;
            options.precision = ValueOrThrow(learn::PrecisionFromString(precision));
            base::StatusOr<std::unique_ptr<learn::HmrEstimator>> est = [&] {
              py::gil_scoped_release release;
              return learn::HmrEstimator::Load(path, options);
            }();
            return HmrEstimatorHandle{ValueOrThrow(std::move(est))};
          },
          // "auto" as `posewatch estimate --precision` defaults, so that the module and the CLI give the same
          // numbers for the same call.
          py::arg("path"), py::arg("device") = "cpu", py::arg("body_model") = "", py::arg("precision") = "auto",
          "Reads a model file written by `posewatch train-estimator` (or save()). device: 'cpu', 'cuda' or "
          "'cuda:N'; body_model: '' = the one recorded in the file, else 'builtin' or a path of the same vertex "
          "count; precision: 'fp32', 'bf16' (bfloat16 mixed precision on AVX-512 BF16 CPUs, fp32 elsewhere) or "
          "'auto' (bf16 where the CPU has it, as the CLI's default). Raises NotFoundError (missing file), StatusError (DATA_LOSS: not a posewatch-hmr file, e.g. "
          "an ATOM model; UNAVAILABLE: device), InvalidArgumentError (body model of another vertex count).")
      .def_static(
          "create",
          [](uint64_t seed, const py::handle& body_model, const std::string& backbone, int input_size,
             int base_width, int iterations, int regressor_hidden, int num_betas, const py::handle& mean_rotmat,
             const py::handle& mean_betas, const py::handle& mean_camera) {
            learn::HmrModelInfo info;
            info.architecture.backbone = ValueOrThrow(learn::BackboneFromString(backbone));
            info.architecture.input_size = input_size;
            info.architecture.base_width = base_width;
            info.architecture.iterations = iterations;
            info.architecture.regressor_hidden = regressor_hidden;
            info.architecture.num_betas = num_betas;
            info.mean = MeanArg(mean_rotmat, mean_betas, mean_camera, num_betas);
            std::shared_ptr<const body::BodyModel> model = BodyModelArg(body_model);
            if (py::isinstance<py::str>(body_model)) info.body_model = body_model.cast<std::string>();
            base::StatusOr<std::unique_ptr<learn::HmrEstimator>> est = [&] {
              py::gil_scoped_release release;
              return learn::HmrEstimator::Create(info, model, seed);
            }();
            return HmrEstimatorHandle{ValueOrThrow(std::move(est))};
          },
          py::arg("seed") = 0, py::arg("body_model") = py::none(), py::arg("backbone") = "resnet18",
          py::arg("input_size") = learn::HmrArchitecture{}.input_size,
          py::arg("base_width") = learn::HmrArchitecture{}.base_width,
          py::arg("iterations") = learn::HmrArchitecture{}.iterations,
          py::arg("regressor_hidden") = learn::HmrArchitecture{}.regressor_hidden,
          py::arg("num_betas") = learn::HmrArchitecture{}.num_betas, py::arg("mean_rotmat") = py::none(),
          py::arg("mean_betas") = py::none(), py::arg("mean_camera") = py::none(),
          R"doc(A freshly initialised, untrained network (same seed = same weights), running in fp32: for tests
and as the starting point of training. The architecture arguments are HmrArchitecture's (backbone 'resnet18' / 'resnet34'
/ 'resnet50', input_size a multiple of 32 in [32, 512], ...); the mean parameters (the regressor's starting
point) default to the rest pose upright in the camera frame, zero betas and camera [0.9, 0, 0]. body_model: None
(built-in), a BodyModel or a path; it needs the 'h36m' regressor. Raises InvalidArgumentError naming the field.)doc")
      .def("save", [](const HmrEstimatorHandle& self, const py::handle& path_obj) {
            const std::string path = py::str(py::module_::import("os").attr("fspath")(path_obj)).cast<std::string>();
            py::gil_scoped_release release;
            ThrowIfError(self.estimator->Save(path));
          }, py::arg("path"), "Writes the model file (atomically) that load() and `posewatch estimate` read.")
      .def("estimate", &Estimate, py::arg("image"), py::arg("center"), py::arg("scale"),
           R"doc(The network's output for one person: image [H,W,3] uint8 BGR (the full frame, viewed without a
copy), center [2] and scale (the box, GraphCMR/SPIN: side / 200) in its pixels. Returns a dict: pred_vertices
[V,3], pred_camera [3] [s, tx, ty], pred_rotmat [24,3,3], pred_betas [B], pred_pose [72] (float32, GraphCMR's
conventions), pred_features [F] (the network's internals, for MonitorSuite.evaluate(..., pred_features=) with a
white-box probe), valid (bool) and reason ('' when valid; NaN arrays when not). The GIL is released.)doc")
      .def("estimate_batch", &EstimateBatch, py::arg("images"), py::arg("centers"), py::arg("scales"),
           R"doc(estimate() of N people at once (max_batch per network call, as `posewatch estimate`): images (N
[H,W,3] uint8 BGR images; the same image may repeat), centers [N,2], scales [N]. Returns the same keys with a
leading N: pred_vertices [N,V,3], ..., valid [N] bool, reason (N strings). The GIL is released.)doc")
      .def_property_readonly("name", [](const HmrEstimatorHandle& s) { return s.estimator->name(); })
      .def_property_readonly("body_model", [](const HmrEstimatorHandle& s) {
        return BodyModelHandle{s.estimator->body_model_ptr()};
      }, "The body model of the outputs (pass it to MonitorSuite(body_model=...)).")
      .def_property_readonly("architecture",
                             [](const HmrEstimatorHandle& s) { return ArchitectureDict(s.estimator->info()); },
                             "The recorded HmrArchitecture fields, crop_size and body_model, as a dict.")
      .def_property_readonly("max_batch", [](const HmrEstimatorHandle& s) { return s.estimator->max_batch(); })
      .def_property_readonly(
          "precision", [](const HmrEstimatorHandle& s) { return std::string(learn::ToString(s.estimator->precision())); },
          "The arithmetic it runs in: 'fp32' or 'bf16' (what load()'s precision resolved to on this CPU).")
      .def_property_readonly("num_parameters", [](const HmrEstimatorHandle& s) { return s.estimator->NumParameters(); })
      .def("__repr__", [](const HmrEstimatorHandle& s) {
        const learn::HmrArchitecture& a = s.estimator->info().architecture;
        return "<posewatch.HmrEstimator " + std::string(learn::ToString(a.backbone)) + " at " +
               std::to_string(a.input_size) + " px, " + std::to_string(s.estimator->NumParameters()) +
               " parameters>";
      });
}

}  // namespace posewatch::python
