#!/usr/bin/env bash
# bench/distributed_train.sh — ATOM training throughput of one process against `posewatch launch` ranks on this
# machine (README "Training on several machines"). Makes its own studio split (synth), then trains the CPU default
# (ResNet-18 at 128 px) for EPOCHS epochs with the same global batch both ways:
#   single   posewatch --threads T train --batch B
#   ranks    posewatch launch --nproc N --threads-per-rank T/N -- train --batch B/N
# and prints the images per second of the training steps (the summary's img/s, validation excluded), per epoch and
# the mean over epochs 2.. (epoch 1 warms up oneDNN).
#   bash bench/distributed_train.sh            # N=2 ranks, T=2 threads, B=32, 3 epochs, 40 x 10 samples
#   N=2 T=2 B=32 EPOCHS=3 SEQUENCES=40 bash bench/distributed_train.sh
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-build/bin/posewatch}
N=${N:-2}; T=${T:-2}; B=${B:-32}; EPOCHS=${EPOCHS:-3}; SEQUENCES=${SEQUENCES:-40}
WORK=${WORK:-$(mktemp -d "${TMPDIR:-/tmp}/posewatch_dist_bench.XXXXXX")}
trap 'rm -rf "$WORK"' EXIT
[ -x "$BIN" ] || { echo "distributed_train.sh: $BIN missing: run make first" >&2; exit 1; }
PY=/usr/bin/python3

"$BIN" --quiet synth --domain studio --sequences "$SEQUENCES" --frames 10 --seed 5 --out "$WORK/split" >/dev/null
common=(train --data "$WORK/split" --epochs "$EPOCHS" --patience 0 --seed 1)

report() {  # name summary.json
  "$PY" - "$1" "$2" <<'PYEOF'
import json, sys
name, path = sys.argv[1], sys.argv[2]
e = json.load(open(path))["epochs"]
rates = [r["images_per_s"] for r in e]
later = rates[1:] or rates
print(f"{name:34s} img/s per epoch {' '.join(f'{r:6.1f}' for r in rates)}   mean of epochs 2..: {sum(later)/len(later):6.1f}")
PYEOF
}

"$BIN" --quiet --threads "$T" "${common[@]}" --batch "$B" --out "$WORK/single.pt" >/dev/null
report "1 process x $T threads, batch $B" "$WORK/single.train.json"
per_rank=$(( T / N > 0 ? T / N : 1 ))
"$BIN" --quiet launch --nproc "$N" --threads-per-rank "$per_rank" -- "${common[@]}" --batch $(( B / N )) \
  --out "$WORK/ranks.pt" >/dev/null
report "$N ranks x $per_rank thread(s), batch $(( B / N )) each" "$WORK/ranks.train.json"
"$BIN" --quiet launch --nproc "$N" --threads-per-rank "$per_rank" -- "${common[@]}" --batch $(( B / N )) \
  --no-sync-bn --out "$WORK/ranks_nosync.pt" >/dev/null
report "  the same, --no-sync-bn" "$WORK/ranks_nosync.train.json"
