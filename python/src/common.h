// python/src/common.h — what every binding file shares: Status -> Python exceptions, checked numpy arguments,
// numpy results that own (or view) C++ memory, and the two-phase registration entry points.
//
// Registration (Open3D's split): module.cc first calls every Declare*(m), which only creates the Python classes,
// then every Define*(m), which adds methods and functions. Signatures in docstrings can then name any class of
// any file, whatever the order of the files.
//
// Argument checks: a numpy argument is converted with the helpers below, which name the argument, the expected
// shape and dtype and what was found:
//   "pred_vertices: expected a float array of shape [5260,3], found float32 array of shape (5260, 2)"
// Floating dtypes (float16/32/64) are accepted where float32 is computed on and converted when needed; C- and
// Fortran-ordered and strided arrays are accepted (copied only when the layout differs from what C++ reads).
// Anything numpy.asarray accepts works (lists, torch tensors through .numpy()).
//
// Thread-safety: the helpers need the GIL; the values they return (Eigen matrices, cv::Mat views) do not.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <opencv2/core.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "posewatch/base/status.h"
#include "posewatch/body/body_model.h"
#include "posewatch/geometry/camera.h"
#include "posewatch/geometry/types.h"

namespace posewatch::python {

namespace py = pybind11;

// ---- errors ----------------------------------------------------------------------------------------------------

/// A non-OK Status on its way to Python. Translated to posewatch.NotFoundError (a FileNotFoundError) for
/// kNotFound, posewatch.InvalidArgumentError (a ValueError) for kInvalidArgument and kOutOfRange, and
/// posewatch.StatusError (a RuntimeError) for every other code; each has `.code` ("NOT_FOUND", ...), and its
/// message is Status::ToString(), the text the CLI prints after "posewatch <command>: error: ".
class StatusException : public std::exception {
 public:
  explicit StatusException(base::Status status) : status_(std::move(status)), what_(status_.ToString()) {}
  const base::Status& status() const { return status_; }
  const char* what() const noexcept override { return what_.c_str(); }

 private:
  base::Status status_;
  std::string what_;
};

inline void ThrowIfError(const base::Status& status) {
  if (!status.ok()) throw StatusException(status);
}
template <typename T>
T ValueOrThrow(base::StatusOr<T>&& s) {
  if (!s.ok()) throw StatusException(s.status());
  return std::move(s).value();
}
/// Throws an InvalidArgumentError with `message` (argument errors found by the bindings themselves).
[[noreturn]] void ThrowInvalidArgument(const std::string& message);

/// Creates posewatch.Error and its subclasses and registers the translator. Call once from the module init.
void RegisterExceptions(py::module_& m);

// ---- numpy arguments -------------------------------------------------------------------------------------------

/// "float32 array of shape (5260, 3)" (or the Python type name for something that is not an array).
std::string Describe(const py::handle& obj);
/// "[N,3]" style text of a shape with -1 printed as `letters[i]`, e.g. FormatShape({-1, 5260, 3}, "NVC").
std::string FormatShape(const std::vector<int64_t>& shape, const char* letters = "NABCDE");

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Int64Array = py::array_t<int64_t, py::array::c_style | py::array::forcecast>;

/// list(obj) for any iterable (a list, tuple, generator, or an array's first axis).
inline py::list AsList(const py::handle& obj) { return py::list(py::reinterpret_borrow<py::object>(obj)); }

/// numpy.asarray(obj). Errors: InvalidArgumentError "name: expected an array, found <type>" when numpy cannot
/// make an array of it.
py::array AsArray(const py::handle& obj, const char* name);

/// A float32 C-contiguous array of exactly `shape` (-1 = any size) from any floating array; the same buffer
/// when obj already is one (no copy). Errors: wrong dtype kind or shape, naming `name`.
FloatArray FloatArg(const py::handle& obj, const char* name,
                                               const std::vector<int64_t>& shape, const char* letters = "NABCDE");
/// As FloatArg, float64.
DoubleArray DoubleArg(const py::handle& obj, const char* name,
                                                 const std::vector<int64_t>& shape, const char* letters = "NABCDE");
/// An int64 C-contiguous array of `shape` from any integer array. Errors: non-integer dtype, wrong shape.
Int64Array IntArg(const py::handle& obj, const char* name,
                                               const std::vector<int64_t>& shape, const char* letters = "NABCDE");

/// [V,3] float -> Points3f (a copy: C++ frames own their mesh). `rows` -1 = any.
geometry::Points3f Points3fArg(const py::handle& obj, const char* name, int64_t rows);
/// [3] float -> GraphCMR camera [s, tx, ty].
geometry::WeakPerspectiveCamera CameraArg(const py::handle& obj, const char* name);
/// center [2] + scale -> crop window.
geometry::CropWindow CropArg(const py::handle& center, const py::handle& scale);

/// An 8-bit image [H,W] or [H,W,C] (C = 1, 3 or 4) as a cv::Mat header over the array's memory when the pixels
/// of a row are contiguous (any row stride; no copy), else over a C-contiguous copy kept in `*keep`. dtype must
/// be uint8 unless `allow_float32` (then float32 too). Errors name `name`, the expected and the found.
cv::Mat ImageArg(const py::handle& obj, const char* name, py::array* keep, bool allow_float32 = false);

// ---- numpy results ---------------------------------------------------------------------------------------------

/// A numpy array that owns `m` (moved into a capsule; no copy). Row-major Eigen matrices only.
template <typename Matrix>
py::array OwningArray(Matrix&& m, std::vector<py::ssize_t> shape) {
  using M = std::decay_t<Matrix>;
  using Scalar = typename M::Scalar;
  static_assert(M::IsRowMajor || M::ColsAtCompileTime == 1, "row-major matrices only");
  auto* owned = new M(std::forward<Matrix>(m));
  py::capsule base(owned, [](void* p) { delete static_cast<M*>(p); });
  return py::array_t<Scalar>(std::move(shape), owned->data(), base);
}
/// A numpy array that owns a std::vector (moved; no copy), shape [n].
template <typename T>
py::array OwningVector(std::vector<T>&& v) {
  auto* owned = new std::vector<T>(std::move(v));
  py::capsule base(owned, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>({static_cast<py::ssize_t>(owned->size())}, owned->data(), base);
}
/// A numpy array sharing a cv::Mat's pixels (the Mat's reference count keeps them alive): [H,W] for one
/// channel, [H,W,C] otherwise. 8U and 32F/32S only.
py::array MatToArray(const cv::Mat& mat);
/// A read-only view of memory owned by `owner` (a Python object kept alive by the array).
py::array ReadOnlyView(const py::dtype& dtype, std::vector<py::ssize_t> shape, const void* data, py::handle owner);

// ---- objects shared between files --------------------------------------------------------------------------------

/// posewatch.BodyModel: a shared, immutable body model (the built-in one is not copied).
struct BodyModelHandle {
  std::shared_ptr<const body::BodyModel> model;
};
/// The model a `body_model=` argument names: None -> the built-in model, a BodyModel, or a path / "builtin".
std::shared_ptr<const body::BodyModel> BodyModelArg(const py::handle& obj);

// ---- two-phase registration ------------------------------------------------------------------------------------

void DeclareBody(py::module_& m);
void DefineBody(py::module_& m);
void DefineRender(py::module_& m);
void DeclareData(py::module_& m);
void DefineData(py::module_& m);
void DeclareMonitors(py::module_& m);
void DefineMonitors(py::module_& m);
void DefineEval(py::module_& m);
#ifdef POSEWATCH_PYTHON_WITH_LEARN
void DeclareLearn(py::module_& m);  // learn.cc: HmrEstimator (LibTorch builds)
void DefineLearn(py::module_& m);
#endif

}  // namespace posewatch::python
