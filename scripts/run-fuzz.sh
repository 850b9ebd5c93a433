#!/usr/bin/env bash
# make fuzz [FUZZ_SECONDS=N] [FUZZERS="npy npz ..."] — builds the libFuzzer harnesses of fuzz/ with clang, ASan and
# UBSan in build-fuzz/ (never the default build) and runs each for N seconds (default 20) over a copy of its
# committed seed corpus (fuzz/corpus/<name>) with its dictionary (fuzz/dicts/<name>.dict). Prints, per harness,
# the executions, the coverage (libFuzzer's cov = edges, ft = features) and the crashes; a crash input is kept in
# build-fuzz/artifacts/ and the script exits 1. The summary also goes to build-fuzz/fuzz_summary.md.
# The seed corpora are made by fuzz/make_seeds.py (committed; `python3 fuzz/make_seeds.py` rewrites them), except
# learn_models' (the learn module's model and checkpoint loaders): fuzz_learn_models_seeds writes it into
# build-fuzz/seeds/learn_models/ before each run, since even the smallest networks are hundreds of KiB.
# learn_metadata's seeds (the JSON records of those files) come the same way from fuzz_learn_metadata_seeds.
# learn_models and learn_metadata need LibTorch (Debian's libtorch-dev): the build is configured with POSEWATCH_WITH_TORCH=ON when
# LibTorch's CMake package is installed (FUZZ_WITH_TORCH=OFF skips it) and the harness is then in the default list.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER=${FUZZ_SECONDS:-20}
BUILD=${FUZZ_BUILD_DIR:-build-fuzz}
JOBS=${JOBS:-$(nproc)}
ALL="npy_header npy npz csv body_model dataset_json predictions score_csv image_header reject_rules shard_line mot_boxes"
CXX_CLANG=$(command -v clang++-14 || command -v clang++ || true)
if [ -z "$CXX_CLANG" ]; then
  echo "run-fuzz: clang++ not found (sudo apt-get install clang-14 libclang-rt-14-dev)" >&2; exit 1
fi
WITH_TORCH=${FUZZ_WITH_TORCH:-}
if [ -z "$WITH_TORCH" ]; then
  WITH_TORCH=OFF
  compgen -G "/usr/lib/*/cmake/Torch/TorchConfig.cmake" >/dev/null && WITH_TORCH=ON
fi
if [ ! -f "$BUILD/build.ninja" ]; then
  CC=${CXX_CLANG/++/} CXX=$CXX_CLANG cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release \
    -DPOSEWATCH_BUILD_FUZZERS=ON -DPOSEWATCH_BUILD_TESTS=OFF -DPOSEWATCH_BUILD_BENCHMARKS=OFF \
    -DPOSEWATCH_BUILD_PYTHON=OFF -DPOSEWATCH_WITH_TORCH="$WITH_TORCH" >/dev/null
fi
if grep -q '^POSEWATCH_WITH_TORCH:BOOL=ON' "$BUILD/CMakeCache.txt"; then
  ALL="$ALL learn_models learn_metadata"
fi
FUZZERS=${FUZZERS:-$ALL}
targets=""
for f in $FUZZERS; do
  targets="$targets fuzz_$f"
  [ -f "fuzz/${f}_seeds.cc" ] && targets="$targets fuzz_${f}_seeds"
done
cmake --build "$BUILD" -j "$JOBS" --target $targets
# Uninstrumented system libraries (OpenCV, libzip) allocate outside ASan's view of leaks at exit; leaks inside
# posewatch are still reported by the per-input leak check (-detect_leaks=1).
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:symbolize=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$(pwd)/scripts/sanitizers/lsan.supp:print_suppressions=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
mkdir -p "$BUILD/artifacts"
summary="$BUILD/fuzz_summary.md"
{
  echo "| harness | seconds | executions | exec/s | cov (edges) | ft (features) | corpus | crashes |"
  echo "|---|---|---|---|---|---|---|---|"
} > "$summary"
failed=0
for f in $FUZZERS; do
  work="$BUILD/corpus/$f"
  rm -rf "$work" && mkdir -p "$work"
  dict=""
  [ -f "fuzz/dicts/$f.dict" ] && dict="-dict=fuzz/dicts/$f.dict"
  log="$BUILD/fuzz_$f.log"
  seeds="fuzz/corpus/$f"
  max_len=65536
  if [ -f "fuzz/${f}_seeds.cc" ]; then
    # Seeds written by the harness's own writer; -max_len must cover the largest, or libFuzzer cuts it.
    # Small committed inputs (fuzz/corpus/<name>/, the bugs found so far) join them.
    seeds="$BUILD/seeds/$f"
    rm -rf "$seeds"
    ASAN_OPTIONS=detect_leaks=0 "$BUILD/fuzz/fuzz_${f}_seeds" "$seeds"
    largest=$(find "$seeds" -type f -printf '%s\n' | sort -n | tail -1)
    max_len=$(( largest + largest / 4 ))
    [ "$max_len" -lt 65536 ] && max_len=65536  # small JSON seeds (learn_metadata): room for mutations to grow
    [ -d "fuzz/corpus/$f" ] && seeds="$seeds fuzz/corpus/$f"
  fi
  # A harness removes its scratch folder at a normal exit only (a crash or a timeout kill leaves it): give each
  # run a TMPDIR of its own and remove it afterwards.
  scratch="$BUILD/tmp/$f"
  rm -rf "$scratch" && mkdir -p "$scratch"
  set +e
  TMPDIR="$(pwd)/$scratch" "$BUILD/fuzz/fuzz_$f" "$work" $seeds $dict -max_total_time="$SECONDS_PER" -print_final_stats=1 \
    -timeout=10 -rss_limit_mb=2048 -max_len="$max_len" -artifact_prefix="$BUILD/artifacts/$f-" >"$log" 2>&1
  rc=$?
  set -e
  rm -rf "$scratch"
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
  last=$(grep -E '^#[0-9]+' "$log" | tail -1)
  cov=$(echo "$last" | grep -o 'cov: [0-9]*' | grep -o '[0-9]*' || echo "?")
  ft=$(echo "$last" | grep -o 'ft: [0-9]*' | grep -o '[0-9]*' || echo "?")
  corp=$(echo "$last" | grep -o 'corp: [0-9]*' | grep -o '[0-9]*' || echo "?")
  crashes=0
  if [ $rc -ne 0 ]; then crashes=1; failed=1; fi
  printf "%-13s %4ss  %10s execs  %7s/s  cov %5s  ft %6s  corpus %5s  crashes %s\n" "$f" "$SECONDS_PER" "$execs" \
    "$rate" "$cov" "$ft" "$corp" "$crashes"
  echo "| $f | $SECONDS_PER | $execs | $rate | $cov | $ft | $corp | $crashes |" >> "$summary"
  if [ $rc -ne 0 ]; then
    echo "run-fuzz: fuzz_$f failed (exit $rc); log $log; input in $BUILD/artifacts/" >&2
    grep -E 'ERROR|FUZZ_CHECK|runtime error|==[0-9]+==' "$log" | head -20 >&2 || true
  fi
done
echo "summary: $summary"
exit $failed
