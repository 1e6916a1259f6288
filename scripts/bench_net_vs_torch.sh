#!/usr/bin/env bash
# The encoder's train step and inference, burn (wildhand bench net) against PyTorch
# (scripts/bench_torch_resnet.py: the same ResNet, batch, sizes and loss), on this machine.
# The two run in turn, ROUNDS times (burn, PyTorch, burn, PyTorch, ...), so a machine that
# speeds up or slows down during the run moves both alike; each round's ratio is taken from
# that round's two medians, and the ratio printed is the median of the rounds' ratios, with
# their spread. Prints every JSON line, then the summary.
set -euo pipefail
cd "$(dirname "$0")/.."
DEPTH=${DEPTH:-50}; BATCH=${BATCH:-8}; SIZE=${SIZE:-224}; ISIZE=${ISIZE:-320}; REPS=${REPS:-3}; ROUNDS=${ROUNDS:-3}
BIN=${BIN:-target/release/wildhand}
[ -x "$BIN" ] || cargo build --release -q -p wildhand
lines=()
for ((r = 1; r <= ROUNDS; r++)); do
  burn=$("$BIN" bench net --depth "resnet$DEPTH" --batch "$BATCH" --size "$SIZE" --infer-size "$ISIZE" --reps "$REPS" --json)
  torch=$(python3 scripts/bench_torch_resnet.py --depth "$DEPTH" --batch "$BATCH" --size "$SIZE" --infer-size "$ISIZE" --reps "$REPS")
  echo "round $r burn: $burn"; echo "round $r torch: $torch"
  lines+=("$burn" "$torch")
done
python3 - "${lines[@]}" <<'P'
import json, statistics, sys
runs = [json.loads(x) for x in sys.argv[1:]]
pairs = list(zip(runs[0::2], runs[1::2]))
def summary(key):
    ratios = [b[key]["median"] / t[key]["median"] for b, t in pairs]
    bm = statistics.median(b[key]["median"] for b, _ in pairs)
    tm = statistics.median(t[key]["median"] for _, t in pairs)
    return f"burn {bm:.3f} s, PyTorch {tm:.3f} s, ratio {statistics.median(ratios):.2f}x (rounds {min(ratios):.2f}-{max(ratios):.2f})"
t = pairs[0][1]
print(f"ResNet-{t['depth']}, {len(pairs)} interleaved rounds, medians: train step batch {t['train']['batch']} at {t['train']['size']} px: {summary('train')}; "
      f"inference batch {t['inference']['batch']} at {t['inference']['size']} px: {summary('inference')}")
P
