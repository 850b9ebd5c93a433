#!/usr/bin/env bash
# The reliability smoke of .ci/run (README "Reliability" > "CI"), after `make test`, from the clean clone:
#   1. one clang build with AddressSanitizer + UndefinedBehaviorSanitizer (build-ci/, LibTorch off) holding both
#      the libFuzzer harnesses and the tests, so that one instrumented build serves the two steps below;
#   2. every harness of that build for CI_FUZZ_SECONDS (default 10) over its committed corpus and dictionary
#      (scripts/run-fuzz.sh: a crash, a property failure or a sanitizer report fails the step);
#   3. the parsers' unit tests and the CLI bad-input suite under those sanitizers (ctest; a report aborts the test);
#   4. the two LibTorch harnesses (learn_models, learn_metadata: model files and their JSON records) from a second
#      instrumented build with LibTorch on and nothing but the harnesses (build-ci-torch/), CI_FUZZ_SECONDS each.
# Exit status non-zero on any failure; ctest's closing lines are printed as they are.
# Not here: the bad-input cases that need LibTorch's commands (they skip in the first build; `make test` runs them
# uninstrumented) — an ASan build of every LibTorch command would not fit the time.
#   CI_FUZZ_SECONDS=N   seconds per harness
#   CI_BUILD_DIR=DIR    the instrumented build folder (default build-ci; the LibTorch one is DIR-torch)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${CI_BUILD_DIR:-build-ci}
JOBS=${JOBS:-$(nproc)}
start=$(date +%s)
elapsed() { echo "$(( $(date +%s) - start )) s"; }

POSEWATCH_DEPS_FUZZ=1 bash scripts/install-deps.sh
CXX_CLANG=$(command -v clang++-14 || command -v clang++ || true)
if [ -z "$CXX_CLANG" ]; then
  echo "ci-reliability: clang++ not found (apt-get install clang-14 libclang-rt-14-dev)" >&2; exit 1
fi
if [ ! -f "$BUILD/build.ninja" ]; then
  CC=${CXX_CLANG/++/} CXX=$CXX_CLANG cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release \
    -DPOSEWATCH_BUILD_FUZZERS=ON -DPOSEWATCH_BUILD_TESTS=ON -DPOSEWATCH_BUILD_BENCHMARKS=OFF \
    -DPOSEWATCH_BUILD_PYTHON=OFF -DPOSEWATCH_WITH_TORCH=OFF >/dev/null
fi

# --- 2. the fuzz smoke (run-fuzz.sh builds the harnesses it runs).
FUZZ_BUILD_DIR="$BUILD" FUZZ_WITH_TORCH=OFF FUZZ_SECONDS="${CI_FUZZ_SECONDS:-10}" JOBS="$JOBS" bash scripts/run-fuzz.sh
echo "ci-reliability: fuzz smoke passed ($(elapsed) so far)"

# --- 3. the parsers' unit tests and the bad-input suite, instrumented.
cmake --build "$BUILD" -j "$JOBS" --target base_test io_test monitors_test pipeline_test video_test bad_input_test \
  posewatch_cli
supp="$(pwd)/scripts/sanitizers"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1"
export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export POSEWATCH_BAD_INPUT_AS_LIMIT_MB=0  # ASan reserves terabytes of shadow memory: no RLIMIT_AS
export OPENCV_VIDEOIO_PRIORITY_GPHOTO2=0  # see scripts/run-sanitize.sh
# base: JSON reader, quoting, output files; io: npy / npz / CSV / image headers; the rules file, the shard line
# and merge, the MOT box reader; then the bad-input suite (every command against hostile inputs).
parsers='^(ParseJson|ReadJsonFile|JsonForMessage|JsonLimits|QuoteForMessage|EscapeForMessage|AtomicFile|'
parsers+='WriteFileAtomically|ErrnoStatus|CheckOutputDirectory|CreatedDirectories|RejectRules|MonitorSuiteOptions|'
parsers+='ParseScoreShard|ScoreShardInfo|MergeRefuses|MotBoxesDetector)\.'
# (ctest adds the TMPDIR fixture's setup and cleanup tests to each selection itself.)
(cd "$BUILD" && ctest --output-on-failure --no-tests=error -j "$JOBS" -L '^io$')
(cd "$BUILD" && ctest --output-on-failure --no-tests=error -j "$JOBS" -R "$parsers")
(cd "$BUILD" && ctest --output-on-failure --no-tests=error -j "$JOBS" -L '^bad_input$')
echo "ci-reliability: sanitized tests passed ($(elapsed) so far)"

# --- 4. the LibTorch harnesses (skipped where LibTorch's CMake package is not installed).
if compgen -G "/usr/lib/*/cmake/Torch/TorchConfig.cmake" >/dev/null; then
  FUZZ_BUILD_DIR="$BUILD-torch" FUZZ_WITH_TORCH=ON FUZZERS="learn_models learn_metadata" \
    FUZZ_SECONDS="${CI_FUZZ_SECONDS:-10}" JOBS="$JOBS" bash scripts/run-fuzz.sh
else
  echo "ci-reliability: LibTorch not installed: learn_models and learn_metadata skipped"
fi
echo "ci-reliability: all passed in $(elapsed)"
