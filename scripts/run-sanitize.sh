#!/usr/bin/env bash
# make sanitize — the unit tests under AddressSanitizer + UndefinedBehaviorSanitizer (build-asan/), then the
# concurrency tests under ThreadSanitizer (build-tsan/). gcc, LibTorch off, Release with -O1 -g. Exits 1 on any
# report (undefined behaviour aborts: -fno-sanitize-recover). Suppressions: scripts/sanitizers/*.supp (system
# libraries only; see the comments there).
#   SANITIZE_LABELS="io|monitors|eval"  ctest label regex of the ASan run (default: every module built)
#   SANITIZE_SKIP_TSAN=1                 only the ASan/UBSan run
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS=${JOBS:-$(nproc)}
LABELS=${SANITIZE_LABELS:-}
supp="$(pwd)/scripts/sanitizers"
common=(-G Ninja -DCMAKE_BUILD_TYPE=Release -DPOSEWATCH_BUILD_TESTS=ON -DPOSEWATCH_BUILD_BENCHMARKS=OFF
        -DPOSEWATCH_WITH_TORCH=OFF)

# --- ASan + UBSan: the unit tests (and the CLI, so the CLI tests and the bad-input suite run instrumented).
[ -f build-asan/build.ninja ] || cmake -S . -B build-asan "${common[@]}" -DPOSEWATCH_SANITIZE=address,undefined >/dev/null
cmake --build build-asan -j "$JOBS"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1"
export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export POSEWATCH_BAD_INPUT_AS_LIMIT_MB=0  # ASan reserves terabytes of shadow memory: no RLIMIT_AS
start=$(date +%s)
(cd build-asan && ctest --output-on-failure -j "$JOBS" ${LABELS:+-L "$LABELS"})
echo "sanitize: ASan+UBSan tests passed in $(( $(date +%s) - start )) s${LABELS:+ (labels $LABELS)}"
[ "${SANITIZE_SKIP_TSAN:-0}" = 1 ] && exit 0

# --- TSan: the concurrency tests.
[ -f build-tsan/build.ninja ] || cmake -S . -B build-tsan "${common[@]}" -DPOSEWATCH_SANITIZE=thread >/dev/null
cmake --build build-tsan -j "$JOBS" --target base_test io_test body_test render_test monitors_test synth_test
export TSAN_OPTIONS="suppressions=$supp/tsan.supp:halt_on_error=1:second_deadlock_stack=1"
export POSEWATCH_THREADS=4
start=$(date +%s)
t=build-tsan/tests
$t/base_test --gtest_filter='Threads.*'
$t/io_test --gtest_filter='NpzReader.Concurrent*'
$t/body_test --gtest_filter='BodyModel.ConstMethodsAreSafeToCallFromManyThreads'
$t/render_test --gtest_filter='RenderSilhouette.Concurrent*'
$t/monitors_test --gtest_filter='ScoreDataset.*:MonitorSuite.Concurrent*'
$t/synth_test --gtest_filter='GenerateSplit.SameSeedGivesIdenticalBytesWhateverTheThreadCount:SceneRender.Concurrent*'
echo "sanitize: TSan concurrency tests passed in $(( $(date +%s) - start )) s"
