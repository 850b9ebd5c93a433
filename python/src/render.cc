// python/src/render.cc — GraphCMR's silhouette renderer and the network's crop.
#include "common.h"
#include "posewatch/render/crop_image.h"
#include "posewatch/render/rasterizer.h"

namespace posewatch::python {
namespace {

/// faces=None -> the built-in model's (when the vertex count matches), a BodyModel -> its faces, else [F,3] ints.
geometry::Faces FacesArg(const py::handle& faces, int64_t num_vertices) {
  if (faces.is_none() || py::isinstance<BodyModelHandle>(faces)) {
    std::shared_ptr<const body::BodyModel> model = BodyModelArg(faces);
    if (model->num_vertices() != num_vertices) {
      ThrowInvalidArgument("faces: the body model '" + model->name() + "' has " +
                           std::to_string(model->num_vertices()) + " vertices, the mesh " +
                           std::to_string(num_vertices) + "; pass faces=<[F,3] array> or body_model.faces");
    }
    return model->faces();
  }
  Int64Array f = IntArg(faces, "faces", {-1, 3}, "F");
  geometry::Faces out(f.shape(0), 3);
  for (py::ssize_t i = 0; i < f.size(); ++i) out.data()[i] = static_cast<int32_t>(f.data()[i]);
  return out;
}

py::array RenderSilhouette(const py::handle& vertices, const py::handle& camera, int size, const py::handle& faces) {
  geometry::Points3f v = Points3fArg(vertices, "vertices", -1);
  const geometry::WeakPerspectiveCamera cam = CameraArg(camera, "camera");
  const geometry::Faces f = FacesArg(faces, v.rows());
  if (size < 1 || size > 32767) ThrowInvalidArgument("size: expected 1..32767 px, found " + std::to_string(size));
  base::StatusOr<cv::Mat> sil = [&] {
    py::gil_scoped_release release;
    return render::RenderSilhouetteWeak(v, f, cam, size);
  }();
  return MatToArray(ValueOrThrow(std::move(sil)));
}

py::array CropImage(const py::handle& image, const py::handle& center, const py::handle& scale, int size) {
  py::array keep;
  const cv::Mat img = ImageArg(image, "image", &keep, /*allow_float32=*/true);
  const geometry::CropWindow window = CropArg(center, scale);
  if (!window.IsValid()) {
    ThrowInvalidArgument("center, scale: expected finite values and scale > 0, found center (" +
                         std::to_string(window.center_px.x()) + ", " + std::to_string(window.center_px.y()) +
                         "), scale " + std::to_string(window.scale));
  }
  if (size < 1 || size > 4096) ThrowInvalidArgument("size: expected 1..4096 px, found " + std::to_string(size));
  cv::Mat crop;
  {
    py::gil_scoped_release release;
    crop = render::CropImage(img, window, size);
  }
  if (crop.empty()) {
    ThrowInvalidArgument("crop_image: the window (center (" + std::to_string(window.center_px.x()) + ", " +
                         std::to_string(window.center_px.y()) + "), scale " + std::to_string(window.scale) +
                         ") has an empty pixel window");
  }
  return MatToArray(crop);
}

}  // namespace

void DefineRender(py::module_& m) {
  m.def("render_silhouette", &RenderSilhouette, py::arg("vertices"), py::arg("camera"), py::arg("size") = 224,
        py::arg("faces") = py::none(),
        R"doc(GraphCMR's silhouette of a mesh in the network's crop (render::RenderSilhouetteWeak).

vertices: [V,3] float (metres, camera frame without translation, GraphCMR `pred_vertices`); camera: [3]
[s, tx, ty] (`pred_camera`); faces: None (the built-in model's), a BodyModel, or [F,3] integer indices.
Returns a [size,size] uint8 mask, 255 = covered (f = 5000 px, near 0.1 m, far 100 m: s < 0.446 renders
empty). Raises InvalidArgumentError for NaN vertices or camera values, or face indices outside [0, V).)doc")
      .def("crop_image", &CropImage, py::arg("image"), py::arg("center"), py::arg("scale"), py::arg("size") = 224,
           R"doc(The crop GraphCMR's network sees (render::CropImage): the window of side 200 * scale px around
center (x, y), zero outside the image, resized to [size,size]. image: [H,W] or [H,W,C] uint8 or float32
(channel order kept). Returns an array of the image's dtype and channels. No copy of the input is made.)doc");
}

}  // namespace posewatch::python
