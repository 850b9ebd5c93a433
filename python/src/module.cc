// python/src/module.cc — the `posewatch._posewatch` extension: registers every binding file in two phases
// (Open3D's split: first every class is declared, then every method and function is defined, so docstring
// signatures can name any class), the exceptions, threads and logging.
#include <pybind11/functional.h>

#include "common.h"
#include "posewatch/base/logging.h"
#include "posewatch/base/threads.h"
#include "posewatch/base/version.h"
#ifdef POSEWATCH_PYTHON_WITH_LEARN
#include "posewatch/learn/registry.h"
#include "posewatch/learn/torch_runtime.h"
#endif

namespace posewatch::python {
namespace {

void DefineBase(py::module_& m) {
  m.def(
      "set_threads",
      [](int n) {
        const int threads = base::ConfigureThreads(n);
#ifdef POSEWATCH_PYTHON_WITH_LEARN
        learn::ConfigureTorchThreads(threads);  // as the CLI's --threads: LibTorch's intra-op threads too
#endif
        return threads;
      },
      py::arg("n") = 0,
      "Threads posewatch uses for parallel work (0 = POSEWATCH_THREADS or all cores, as the CLI's --threads; in "
      "LibTorch builds also LibTorch's intra-op threads). Returns the count in force.");
  m.def("num_threads", &base::NumThreads);
  m.def(
      "set_log_level",
      [](const std::string& level) { base::SetLogLevel(ValueOrThrow(base::LogLevelFromString(level))); },
      py::arg("level"), "'debug', 'info' (default), 'warning', 'error' or 'silent'.");
  m.def(
      "set_log_sink",
      [](py::object sink) {
        if (sink.is_none()) {
          base::SetLogSink({});
          return;
        }
        // Messages may come from posewatch's worker threads: take the GIL for the call. Every binding that
        // runs worker threads releases the GIL first, so this cannot deadlock.
        auto holder = std::make_shared<py::object>(std::move(sink));
        // The sink holds a Python object: drop it before the interpreter finalises.
        static bool atexit_registered = false;
        if (!atexit_registered) {
          py::module_::import("atexit").attr("register")(py::cpp_function([] { base::SetLogSink({}); }));
          atexit_registered = true;
        }
        base::SetLogSink([holder](base::LogLevel level, const std::string& message) {
          py::gil_scoped_acquire gil;
          try {
            (*holder)(std::string(base::ToString(level)), message);
          } catch (py::error_already_set& e) {
            e.discard_as_unraisable("posewatch log sink");
          }
        });
      },
      py::arg("sink"),
      "Sends posewatch's log messages to sink(level: str, message: str) instead of stderr (None restores stderr); "
      "posewatch/__init__.py offers posewatch.log_to_python_logging().");
}

}  // namespace
}  // namespace posewatch::python

PYBIND11_MODULE(_posewatch, m) {
  namespace pw = posewatch::python;
  m.doc() = "posewatch: online monitoring of neural 3D human pose estimators (C++ core, see posewatch/__init__.py)";
  m.attr("__version__") = POSEWATCH_VERSION;
#ifdef POSEWATCH_PYTHON_WITH_LEARN
  posewatch::learn::RegisterLearnFactories();
  m.attr("WITH_LEARN") = true;
#else
  m.attr("WITH_LEARN") = false;
#endif
  pw::RegisterExceptions(m);
  // Phase 1: classes.
  pw::DeclareBody(m);
  pw::DeclareData(m);
  pw::DeclareMonitors(m);
#ifdef POSEWATCH_PYTHON_WITH_LEARN
  pw::DeclareLearn(m);
#endif
  // Phase 2: methods and functions.
  pw::DefineBase(m);
  pw::DefineBody(m);
  pw::DefineRender(m);
  pw::DefineData(m);
  pw::DefineMonitors(m);
  pw::DefineEval(m);
#ifdef POSEWATCH_PYTHON_WITH_LEARN
  pw::DefineLearn(m);
#endif
}
