#!/usr/bin/env bash
# The encoder's train step and inference, burn (wildhand bench net) against PyTorch
# (scripts/bench_torch_resnet.py: the same ResNet, batch, sizes and loss), in one run on
# this machine. Prints both JSON lines and the ratios (burn time / PyTorch time).
set -euo pipefail
cd "$(dirname "$0")/.."
DEPTH=${DEPTH:-50}; BATCH=${BATCH:-8}; SIZE=${SIZE:-224}; ISIZE=${ISIZE:-320}; REPS=${REPS:-3}
BIN=${BIN:-target/release/wildhand}
[ -x "$BIN" ] || cargo build --release -q -p wildhand
burn=$("$BIN" bench net --depth "resnet$DEPTH" --batch "$BATCH" --size "$SIZE" --infer-size "$ISIZE" --reps "$REPS" --json)
torch=$(python3 scripts/bench_torch_resnet.py --depth "$DEPTH" --batch "$BATCH" --size "$SIZE" --infer-size "$ISIZE" --reps "$REPS")
echo "$burn"; echo "$torch"
python3 - "$burn" "$torch" <<'P'
import json, sys
b, t = json.loads(sys.argv[1]), json.loads(sys.argv[2])
tr = b["train"]["median"] / t["train"]["median"]
inf = b["inference"]["median"] / t["inference"]["median"]
print(f"ResNet-{t['depth']}: train step batch {t['train']['batch']} at {t['train']['size']} px: burn {b['train']['median']:.3f} s, PyTorch {t['train']['median']:.3f} s, ratio {tr:.2f}x; "
      f"inference batch {t['inference']['batch']} at {t['inference']['size']} px: burn {b['inference']['median']:.3f} s, PyTorch {t['inference']['median']:.3f} s, ratio {inf:.2f}x")
P
