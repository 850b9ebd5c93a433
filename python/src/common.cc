// python/src/common.cc — exceptions, argument conversion and result arrays shared by the binding files.
#include "common.h"

#include <sstream>

namespace posewatch::python {
namespace {

PyObject* g_error = nullptr;
PyObject* g_not_found = nullptr;
PyObject* g_invalid_argument = nullptr;
PyObject* g_status_error = nullptr;

PyObject* ExceptionTypeFor(base::StatusCode code) {
  switch (code) {
    case base::StatusCode::kNotFound:
      return g_not_found;
    case base::StatusCode::kInvalidArgument:
    case base::StatusCode::kOutOfRange:
      return g_invalid_argument;
    default:
      return g_status_error;
  }
}

void RaiseStatus(const base::Status& status) {
  PyObject* type = ExceptionTypeFor(status.code());
  py::object exc = py::reinterpret_borrow<py::object>(type)(status.ToString());
  exc.attr("code") = std::string(base::ToString(status.code()));
  PyErr_SetObject(type, exc.ptr());
}

PyObject* NewException(const char* name, const char* doc, py::tuple bases) {
  PyObject* type = PyErr_NewExceptionWithDoc(name, doc, bases.ptr(), nullptr);
  if (type == nullptr) throw py::error_already_set();
  return type;
}

bool ShapeMatches(const py::array& a, const std::vector<int64_t>& shape) {
  if (a.ndim() != static_cast<py::ssize_t>(shape.size())) return false;
  for (size_t i = 0; i < shape.size(); ++i) {
    if (shape[i] >= 0 && a.shape(static_cast<py::ssize_t>(i)) != shape[i]) return false;
  }
  return true;
}

template <typename T>
py::array_t<T, py::array::c_style | py::array::forcecast> CheckedArg(const py::handle& obj, const char* name,
                                                                     const std::vector<int64_t>& shape,
                                                                     const char* letters, char kind,
                                                                     const char* kind_text) {
  py::array a = AsArray(obj, name);
  const char found_kind = a.dtype().kind();
  const bool kind_ok = kind == 'i' ? (found_kind == 'i' || found_kind == 'u') : found_kind == kind;
  if (!kind_ok || !ShapeMatches(a, shape)) {
    ThrowInvalidArgument(std::string(name) + ": expected " + kind_text + " array of shape " +
                         FormatShape(shape, letters) + ", found " + Describe(a));
  }
  return py::array_t<T, py::array::c_style | py::array::forcecast>::ensure(a);
}

}  // namespace

void ThrowInvalidArgument(const std::string& message) { throw StatusException(base::InvalidArgumentError(message)); }

void RegisterExceptions(py::module_& m) {
  g_error = NewException("posewatch.Error",
                         "Base of every posewatch error. `code` is the C++ StatusCode name (\"NOT_FOUND\", ...); "
                         "the message is what the CLI prints.",
                         py::make_tuple(py::handle(PyExc_Exception)));
  g_not_found = NewException("posewatch.NotFoundError", "A file, key or id does not exist (kNotFound).",
                             py::make_tuple(py::handle(g_error), py::handle(PyExc_FileNotFoundError)));
  g_invalid_argument =
      NewException("posewatch.InvalidArgumentError",
                   "A value, option, shape or dtype is outside its documented range (kInvalidArgument, kOutOfRange).",
                   py::make_tuple(py::handle(g_error), py::handle(PyExc_ValueError)));
  g_status_error = NewException("posewatch.StatusError",
                                "Any other failure (kDataLoss, kFailedPrecondition, kUnavailable, kInternal, ...).",
                                py::make_tuple(py::handle(g_error), py::handle(PyExc_RuntimeError)));
  m.add_object("Error", py::handle(g_error));
  m.add_object("NotFoundError", py::handle(g_not_found));
  m.add_object("InvalidArgumentError", py::handle(g_invalid_argument));
  m.add_object("StatusError", py::handle(g_status_error));
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const StatusException& e) {
      RaiseStatus(e.status());
    }
  });
}

std::string Describe(const py::handle& obj) {
  if (!py::isinstance<py::array>(obj)) return std::string(py::str(py::type::handle_of(obj).attr("__name__")));
  const py::array a = py::reinterpret_borrow<py::array>(obj);
  std::ostringstream os;
  os << std::string(py::str(a.dtype())) << " array of shape (";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) os << (i ? ", " : "") << a.shape(i);
  os << (a.ndim() == 1 ? ",)" : ")");
  return os.str();
}

std::string FormatShape(const std::vector<int64_t>& shape, const char* letters) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i) s += ",";
    s += shape[i] >= 0 ? std::to_string(shape[i]) : std::string(1, letters[i % std::char_traits<char>::length(letters)]);
  }
  return s + "]";
}

py::array AsArray(const py::handle& obj, const char* name) {
  if (py::isinstance<py::array>(obj)) return py::reinterpret_borrow<py::array>(obj);
  try {
    py::object a = py::module_::import("numpy").attr("asarray")(obj);
    if (!py::isinstance<py::array>(a) || a.attr("dtype").attr("kind").cast<std::string>() == "O") {
      ThrowInvalidArgument(std::string(name) + ": expected an array, found " + Describe(obj));
    }
    return a.cast<py::array>();
  } catch (py::error_already_set& e) {
    ThrowInvalidArgument(std::string(name) + ": expected an array, found " + Describe(obj) + " (numpy: " +
                         e.what() + ")");
  }
}

FloatArray FloatArg(const py::handle& obj, const char* name,
                                               const std::vector<int64_t>& shape, const char* letters) {
  return CheckedArg<float>(obj, name, shape, letters, 'f', "a float");
}
DoubleArray DoubleArg(const py::handle& obj, const char* name,
                                                 const std::vector<int64_t>& shape, const char* letters) {
  return CheckedArg<double>(obj, name, shape, letters, 'f', "a float");
}
Int64Array IntArg(const py::handle& obj, const char* name,
                                               const std::vector<int64_t>& shape, const char* letters) {
  return CheckedArg<int64_t>(obj, name, shape, letters, 'i', "an integer");
}

geometry::Points3f Points3fArg(const py::handle& obj, const char* name, int64_t rows) {
  auto a = FloatArg(obj, name, {rows, 3}, "V");
  return Eigen::Map<const geometry::Points3f>(a.data(), a.shape(0), 3);
}

geometry::WeakPerspectiveCamera CameraArg(const py::handle& obj, const char* name) {
  auto a = DoubleArg(obj, name, {3});
  return {a.at(0), a.at(1), a.at(2)};
}

geometry::CropWindow CropArg(const py::handle& center, const py::handle& scale) {
  auto c = DoubleArg(center, "center", {2});
  geometry::CropWindow w;
  w.center_px = Eigen::Vector2d(c.at(0), c.at(1));
  try {
    w.scale = py::float_(py::reinterpret_borrow<py::object>(scale)).cast<double>();
  } catch (py::error_already_set&) {
    ThrowInvalidArgument("scale: expected a number (box side / 200), found " + Describe(scale));
  }
  return w;
}

cv::Mat ImageArg(const py::handle& obj, const char* name, py::array* keep, bool allow_float32) {
  py::array a = AsArray(obj, name);
  const py::dtype dt = a.dtype();
  const bool u8 = dt.kind() == 'u' && dt.itemsize() == 1;
  const bool f32 = allow_float32 && dt.kind() == 'f' && dt.itemsize() == 4;
  const int channels = a.ndim() == 3 ? static_cast<int>(a.shape(2)) : 1;
  const bool shape_ok = (a.ndim() == 2 || (a.ndim() == 3 && (channels == 1 || channels == 3 || channels == 4))) &&
                        a.shape(0) > 0 && a.shape(1) > 0;
  if (!(u8 || f32) || !shape_ok) {
    ThrowInvalidArgument(std::string(name) + ": expected " + (allow_float32 ? "a uint8 or float32" : "a uint8") +
                         " image of shape [H,W] or [H,W,C] with C in {1, 3, 4} (BGR for colour), found " + Describe(a));
  }
  const py::ssize_t item = dt.itemsize();
  const bool rows_contiguous = a.strides(0) >= a.shape(1) * channels * item && a.strides(1) == channels * item &&
                               (a.ndim() == 2 || a.strides(2) == item);
  if (!rows_contiguous) {
    if (u8) {
      a = py::array_t<uint8_t, py::array::c_style>::ensure(a);
    } else {
      a = py::array_t<float, py::array::c_style>::ensure(a);
    }
    if (!a) throw py::error_already_set();
  }
  *keep = a;
  return cv::Mat(static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1)), CV_MAKETYPE(u8 ? CV_8U : CV_32F, channels),
                 const_cast<void*>(a.data()), static_cast<size_t>(a.strides(0)));
}

py::array MatToArray(const cv::Mat& mat) {
  if (mat.empty()) return py::array_t<uint8_t>(std::vector<py::ssize_t>{0, 0});
  py::dtype dtype;
  switch (mat.depth()) {
    case CV_8U: dtype = py::dtype::of<uint8_t>(); break;
    case CV_32F: dtype = py::dtype::of<float>(); break;
    case CV_32S: dtype = py::dtype::of<int32_t>(); break;
    default: throw std::logic_error("MatToArray: unsupported depth");
  }
  auto* owned = new cv::Mat(mat);  // shares the pixels; the reference count keeps them alive
  py::capsule base(owned, [](void* p) { delete static_cast<cv::Mat*>(p); });
  const py::ssize_t elem = static_cast<py::ssize_t>(mat.elemSize1());
  std::vector<py::ssize_t> shape = {mat.rows, mat.cols};
  std::vector<py::ssize_t> strides = {static_cast<py::ssize_t>(mat.step[0]), static_cast<py::ssize_t>(mat.elemSize())};
  if (mat.channels() > 1) {
    shape.push_back(mat.channels());
    strides.push_back(elem);
  }
  return py::array(dtype, shape, strides, owned->data, base);
}

py::array ReadOnlyView(const py::dtype& dtype, std::vector<py::ssize_t> shape, const void* data, py::handle owner) {
  py::array a(dtype, std::move(shape), data, owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

std::shared_ptr<const body::BodyModel> BodyModelArg(const py::handle& obj) {
  if (obj.is_none()) return std::shared_ptr<const body::BodyModel>(&body::BodyModel::Builtin(), [](const void*) {});
  if (py::isinstance<BodyModelHandle>(obj)) return obj.cast<const BodyModelHandle&>().model;
  if (py::isinstance<py::str>(obj)) {
    const std::string path = obj.cast<std::string>();
    base::StatusOr<body::BodyModel> model = [&] {
      py::gil_scoped_release release;
      return body::BodyModel::Load(path);
    }();
    return std::make_shared<const body::BodyModel>(ValueOrThrow(std::move(model)));
  }
  ThrowInvalidArgument("body_model: expected None (the built-in model), a posewatch.BodyModel or a path, found " +
                       Describe(obj));
}

}  // namespace posewatch::python
