#!/usr/bin/env bash
# make sanitize — the unit tests under AddressSanitizer + UndefinedBehaviorSanitizer (build-asan/), then the
# concurrency tests under ThreadSanitizer (build-tsan/). gcc, LibTorch off, Release with -O1 -g. Exits 1 on any
# report (undefined behaviour aborts: -fno-sanitize-recover). Suppressions: scripts/sanitizers/*.supp (system
# libraries only; see the comments there).
#   SANITIZE_LABELS="io|monitors|eval"  ctest label regex of the ASan run (default: every module built); a regex
#                                        that selects no test fails the run (ctest --no-tests=error), and so does
#                                        a TSan filter that matches no test (run_tsan below)
#   SANITIZE_SKIP_TSAN=1                 only the ASan/UBSan run
#   SANITIZE_SKIP_ASAN=1                 only the TSan run
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS=${JOBS:-$(nproc)}
LABELS=${SANITIZE_LABELS:-}
supp="$(pwd)/scripts/sanitizers"
common=(-G Ninja -DCMAKE_BUILD_TYPE=Release -DPOSEWATCH_BUILD_TESTS=ON -DPOSEWATCH_BUILD_BENCHMARKS=OFF
        -DPOSEWATCH_WITH_TORCH=OFF)

# --- ASan + UBSan: the unit tests (and the CLI, so the CLI tests and the bad-input suite run instrumented).
if [ "${SANITIZE_SKIP_ASAN:-0}" != 1 ]; then
  [ -f build-asan/build.ninja ] || cmake -S . -B build-asan "${common[@]}" -DPOSEWATCH_SANITIZE=address,undefined >/dev/null
  cmake --build build-asan -j "$JOBS"
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1"
  export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
  export POSEWATCH_BAD_INPUT_AS_LIMIT_MB=0  # ASan reserves terabytes of shadow memory: no RLIMIT_AS
  # OpenCV's gPhoto2 backend, the last one cv::VideoCapture tries for a file no other backend reads, probes USB
  # cameras through libgphoto2 and libusb, which leak ~22 KB per probe from a plugin they have unloaded by exit
  # (so LSan sees no module name to suppress); WatchVideo.FailsWithNotFound...Unreadable... hit it. Off here.
  export OPENCV_VIDEOIO_PRIORITY_GPHOTO2=0
  start=$(date +%s)
  (cd build-asan && ctest --output-on-failure --no-tests=error -j "$JOBS" ${LABELS:+-L "$LABELS"})
  echo "sanitize: ASan+UBSan tests passed in $(( $(date +%s) - start )) s${LABELS:+ (labels $LABELS)}"
fi
[ "${SANITIZE_SKIP_TSAN:-0}" = 1 ] && exit 0

# --- TSan: the concurrency tests.
[ -f build-tsan/build.ninja ] || cmake -S . -B build-tsan "${common[@]}" -DPOSEWATCH_SANITIZE=thread >/dev/null
cmake --build build-tsan -j "$JOBS" --target base_test io_test body_test render_test monitors_test synth_test \
  pipeline_test
export TSAN_OPTIONS="suppressions=$supp/tsan.supp:halt_on_error=1:second_deadlock_stack=1"
export POSEWATCH_THREADS=4
# Runs BINARY with the gtest FILTER after checking that every ':'-separated pattern of FILTER names at least one
# test of BINARY: a test that moved to another program (ScoreDataset.* went from monitors_test to pipeline_test)
# or was renamed must fail the run, not leave it green with nothing run.
run_tsan() {
  local bin=$1 filter=$2 pattern n patterns
  IFS=: read -r -a patterns <<<"$filter"
  for pattern in "${patterns[@]}"; do
    n=$("$bin" --gtest_filter="$pattern" --gtest_list_tests | grep -c '^  ' || true)
    if [ "$n" -eq 0 ]; then
      echo "run-sanitize: filter '$pattern' matches no test in $bin (moved or renamed? see --gtest_list_tests)" >&2
      exit 1
    fi
    echo "sanitize: $(basename "$bin") '$pattern': $n tests"
  done
  "$bin" --gtest_filter="$filter"
}
start=$(date +%s)
t=build-tsan/tests
run_tsan $t/base_test 'Threads.*'
run_tsan $t/io_test 'NpzReader.Concurrent*'
run_tsan $t/body_test 'BodyModel.ConstMethodsAreSafeToCallFromManyThreads'
run_tsan $t/render_test 'RenderSilhouette.Concurrent*'
run_tsan $t/monitors_test 'MonitorSuite.Concurrent*'
run_tsan $t/pipeline_test 'ScoreDataset.*'
run_tsan $t/synth_test 'GenerateSplit.SameSeedGivesIdenticalBytesWhateverTheThreadCount:SceneRender.Concurrent*'
echo "sanitize: TSan concurrency tests passed in $(( $(date +%s) - start )) s"
