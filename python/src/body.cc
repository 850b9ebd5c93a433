// python/src/body.cc — posewatch.BodyModel: loading, the forward pass, faces and joint regressors.
#include <cmath>
#include <cstring>

#include "common.h"
#include "posewatch/base/threads.h"
#include "posewatch/body/rotation.h"

namespace posewatch::python {
namespace {

std::shared_ptr<const body::BodyModel> SharedBuiltin() {
  return std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const void*) {});
}

/// pose [N,72] axis-angle or rotmat [N,24,3,3] -> rotation sets (the CLI's `body forward` conversion).
std::vector<body::RotationSet> RotationsArg(const py::handle& pose) {
  py::array a = AsArray(pose, "pose");
  std::vector<body::RotationSet> rotations;
  if (a.ndim() == 4) {
    FloatArray r = FloatArg(a, "pose", {-1, 24, 3, 3});
    rotations.resize(static_cast<size_t>(r.shape(0)));
    for (py::ssize_t i = 0; i < r.shape(0); ++i) {
      for (int j = 0; j < 24; ++j) {
        const float* m = r.data() + (i * 24 + j) * 9;
        Eigen::Matrix3f R;
        for (int e = 0; e < 9; ++e) R(e / 3, e % 3) = m[e];
        rotations[static_cast<size_t>(i)][static_cast<size_t>(j)] = R;
      }
    }
    return rotations;
  }
  if (a.ndim() != 2 || a.shape(1) != 72 || a.dtype().kind() != 'f') {
    ThrowInvalidArgument("pose: expected a float array of shape [N,72] (axis-angle) or [N,24,3,3] (rotation "
                         "matrices), found " + Describe(a));
  }
  FloatArray p = FloatArg(a, "pose", {-1, 72});
  rotations.resize(static_cast<size_t>(p.shape(0)));
  for (py::ssize_t i = 0; i < p.shape(0); ++i) {
    const float* row = p.data() + 72 * i;
    for (int j = 0; j < 72; ++j) {
      if (!std::isfinite(row[j])) {
        ThrowInvalidArgument("pose: expected finite values, found " + std::to_string(row[j]) + " at [" +
                             std::to_string(i) + "," + std::to_string(j) + "]");
      }
    }
    rotations[static_cast<size_t>(i)] = body::PoseToRotations(row);
  }
  return rotations;
}

py::dict Forward(const BodyModelHandle& self, const py::handle& pose, const py::handle& betas_obj) {
  const body::BodyModel& model = *self.model;
  std::vector<body::RotationSet> rotations = RotationsArg(pose);
  const int64_t n = static_cast<int64_t>(rotations.size());
  FloatArray betas;
  int k = 0;
  if (!betas_obj.is_none()) {
    betas = FloatArg(betas_obj, "betas", {n, -1}, "NB");
    k = static_cast<int>(betas.shape(1));
    if (k > model.num_betas()) {
      ThrowInvalidArgument("betas: expected at most " + std::to_string(model.num_betas()) +
                           " shape coefficients (the model's), found " + std::to_string(k));
    }
  }
  const int64_t V = model.num_vertices();
  const std::vector<std::string> names = model.RegressorNames();
  py::array_t<float> vertices({n, V, int64_t{3}});
  py::array_t<float> joints({n, int64_t{24}, int64_t{3}});
  std::vector<py::array_t<float>> extra;
  std::vector<float*> extra_ptr;
  for (const std::string& name : names) {
    extra.emplace_back(std::vector<int64_t>{n, static_cast<int64_t>(model.regressor(name).rows()), 3});
    extra_ptr.push_back(extra.back().mutable_data());
  }
  float* v_ptr = vertices.mutable_data();
  float* j_ptr = joints.mutable_data();
  const float* b_ptr = k > 0 ? betas.data() : nullptr;
  base::Status first_error;
  {
    py::gil_scoped_release release;
    std::mutex error_mutex;
    base::ParallelFor(n, [&](int64_t i) {
      body::BodyOutput out;
      base::Status s = model.Forward(rotations[static_cast<size_t>(i)], b_ptr ? b_ptr + i * k : nullptr, k, &out);
      for (size_t r = 0; s.ok() && r < names.size(); ++r) {
        base::StatusOr<geometry::Points3f> j = model.Regress(names[r], out.vertices);
        if (!j.ok()) {
          s = j.status();
          break;
        }
        std::memcpy(extra_ptr[r] + i * j->size(), j->data(), sizeof(float) * static_cast<size_t>(j->size()));
      }
      if (!s.ok()) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (first_error.ok()) first_error = s.WithContext("sample " + std::to_string(i));
        return;
      }
      std::memcpy(v_ptr + i * V * 3, out.vertices.data(), sizeof(float) * static_cast<size_t>(V * 3));
      std::memcpy(j_ptr + i * 72, out.joints.data(), sizeof(float) * 72);
    });
  }
  ThrowIfError(first_error);
  py::dict result;
  result["vertices"] = vertices;
  result["joints"] = joints;
  for (size_t r = 0; r < names.size(); ++r) result[py::str("joints_" + names[r])] = extra[r];
  return result;
}

py::array Regress(const BodyModelHandle& self, const std::string& name, const py::handle& vertices_obj) {
  const body::BodyModel& model = *self.model;
  if (!model.HasRegressor(name)) {
    ThrowIfError(model.Regress(name, geometry::Points3f(model.num_vertices(), 3)).status());
  }
  const int64_t V = model.num_vertices();
  py::array a = AsArray(vertices_obj, "vertices");
  const bool batched = a.ndim() == 3;
  FloatArray v = batched ? FloatArg(a, "vertices", {-1, V, 3}, "NVC") : FloatArg(a, "vertices", {V, 3}, "VC");
  const int64_t n = batched ? v.shape(0) : 1;
  const int64_t J = model.regressor(name).rows();
  py::array_t<float> out(batched ? std::vector<int64_t>{n, J, 3} : std::vector<int64_t>{J, 3});
  const float* in = v.data();
  float* dst = out.mutable_data();
  {
    py::gil_scoped_release release;
    for (int64_t i = 0; i < n; ++i) {
      geometry::Points3f mesh = Eigen::Map<const geometry::Points3f>(in + i * V * 3, V, 3);
      geometry::Points3f j = model.Regress(name, mesh).value();
      std::memcpy(dst + i * J * 3, j.data(), sizeof(float) * static_cast<size_t>(J * 3));
    }
  }
  return out;
}

}  // namespace

void DeclareBody(py::module_& m) {
  py::class_<BodyModelHandle>(m, "BodyModel", R"doc(
An SMPL-layout body model (posewatch/body/body_model.h): the built-in, openly licensed `posewatch-body`
model or a user's SMPL `.npz`. Immutable and shareable between threads; model frame: metres, y up, facing +z.

    model = posewatch.BodyModel.builtin()            # generated once (about 0.3 s), then shared
    smpl = posewatch.BodyModel.load("SMPL_NEUTRAL.npz")
    out = model.forward(pose, betas)                 # pose [N,72] axis-angle or [N,24,3,3], betas [N,B]
    out["vertices"]  # [N,V,3] float32
)doc");
}

void DefineBody(py::module_& m) {
  auto cls = py::reinterpret_borrow<py::class_<BodyModelHandle>>(m.attr("BodyModel"));
  cls.def_static(
         "builtin", [] { py::gil_scoped_release release; return BodyModelHandle{SharedBuiltin()}; },
         "The built-in `posewatch-body` model (5 260 vertices, 10 betas, regressors 'h36m' and 'lsp14'), shared.")
      .def_static(
          "load",
          [](const std::string& path) {
            base::StatusOr<body::BodyModel> model = [&] {
              py::gil_scoped_release release;
              return body::BodyModel::Load(path);
            }();
            return BodyModelHandle{std::make_shared<const body::BodyModel>(ValueOrThrow(std::move(model)))};
          },
          py::arg("path"),
          "Loads an SMPL-layout .npz ('builtin' gives the built-in model). Raises NotFoundError (missing file or "
          "key), InvalidArgumentError (wrong dtype or shape), StatusError (DATA_LOSS: corrupt file); the message "
          "starts with the path and names the key.")
      .def("forward", &Forward, py::arg("pose"), py::arg("betas") = py::none(),
           R"doc(The forward pass of N samples (the same numbers as `posewatch body forward`).

pose: [N,72] float axis-angle (joint-major, radians, global orientation first) or [N,24,3,3] local rotation
matrices (used as given); betas: None or [N,K] float with K <= num_betas (missing ones are 0).
Returns a dict of float32 arrays: 'vertices' [N,V,3] and 'joints' [N,24,3] (model frame, metres) and
'joints_<name>' [N,J,3] per extra regressor. The GIL is released; samples run on posewatch's threads.)doc")
      .def("regress", &Regress, py::arg("name"), py::arg("vertices"),
           "Joints [J,3] (or [N,J,3]) of the extra regressor `name` applied to vertices [V,3] (or [N,V,3]), in "
           "the vertices' frame. Raises NotFoundError for an unknown name (the message lists the known ones).")
      .def(
          "regressor",
          [](const py::object& self_obj, const std::string& name) {
            const BodyModelHandle& self = self_obj.cast<const BodyModelHandle&>();
            if (!self.model->HasRegressor(name)) {
              ThrowIfError(self.model->Regress(name, geometry::Points3f(self.model->num_vertices(), 3)).status());
            }
            const geometry::MatrixXfR& r = self.model->regressor(name);
            return ReadOnlyView(py::dtype::of<float>(), {r.rows(), r.cols()}, r.data(), self_obj);
          },
          py::arg("name"),
          "The extra joint regressor `name` as a read-only [J,V] float32 view (no copy; keeps the model alive). "
          "Raises NotFoundError for an unknown name.")
      .def("save", [](const BodyModelHandle& self, const std::string& path) {
            py::gil_scoped_release release;
            ThrowIfError(self.model->SaveNpz(path));
          }, py::arg("path"), "Writes the model as an SMPL-layout .npz (what `posewatch body export-builtin` writes).")
      .def_property_readonly(
          "faces",
          [](const py::object& self_obj) {
            const geometry::Faces& f = self_obj.cast<const BodyModelHandle&>().model->faces();
            return ReadOnlyView(py::dtype::of<int32_t>(), {f.rows(), 3}, f.data(), self_obj);
          },
          "[F,3] int32 triangle vertex indices, counter-clockwise seen from outside (read-only view, no copy).")
      .def_property_readonly(
          "v_template",
          [](const py::object& self_obj) {
            const geometry::Points3f& v = self_obj.cast<const BodyModelHandle&>().model->data().v_template;
            return ReadOnlyView(py::dtype::of<float>(), {v.rows(), 3}, v.data(), self_obj);
          },
          "[V,3] float32 rest-pose template, metres (read-only view).")
      .def_property_readonly("name", [](const BodyModelHandle& s) { return s.model->name(); })
      .def_property_readonly("num_vertices", [](const BodyModelHandle& s) { return s.model->num_vertices(); })
      .def_property_readonly("num_faces", [](const BodyModelHandle& s) { return s.model->num_faces(); })
      .def_property_readonly("num_betas", [](const BodyModelHandle& s) { return s.model->num_betas(); })
      .def_property_readonly("regressor_names", [](const BodyModelHandle& s) { return s.model->RegressorNames(); })
      .def("__repr__", [](const BodyModelHandle& s) {
        return "<posewatch.BodyModel '" + s.model->name() + "': " + std::to_string(s.model->num_vertices()) +
               " vertices, " + std::to_string(s.model->num_faces()) + " faces, " +
               std::to_string(s.model->num_betas()) + " betas>";
      });
}

}  // namespace posewatch::python
