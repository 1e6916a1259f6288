#!/usr/bin/env python3
"""Compare wildhand's TFLite interpreter with Google's runtime (ai-edge-litert, from PyPI;
an outside reference only) on the same input tensors.

  wildhand detect --image IMG --out KP.json --dump DIR
  python3 scripts/detect_litert.py --models ~/.cache/wildhand/mediapipe-0.10.14 DIR [DIR ...]

For each DIR it runs LiteRT's palm model on palm_input.npy and the landmark model on every
landmark_input_K.npy, and prints the largest absolute difference from wildhand's outputs
(palm_regressors.npy, palm_scores.npy, landmark_output_K.npy). With --write FILE it also
stores LiteRT's outputs as an .npz fixture for the Rust test."""
import argparse, glob, json, os, sys
import numpy as np
from ai_edge_litert.interpreter import Interpreter


def runner(path):
    it = Interpreter(model_path=path)
    it.allocate_tensors()
    ins, outs = it.get_input_details(), it.get_output_details()

    def run(x):
        it.set_tensor(ins[0]["index"], x.astype(np.float32))
        it.invoke()
        return {o["name"]: it.get_tensor(o["index"]).copy() for o in outs}
    return run


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--models", required=True)
    ap.add_argument("--lite", action="store_true")
    ap.add_argument("--write")
    ap.add_argument("dirs", nargs="+")
    a = ap.parse_args()
    palm = runner(os.path.join(a.models, "palm_detection_full.tflite"))
    lm = runner(os.path.join(a.models, "hand_landmark_lite.tflite" if a.lite else "hand_landmark_full.tflite"))
    report, fixture, worst = [], {}, 0.0
    for n, d in enumerate(a.dirs):
        x = np.load(os.path.join(d, "palm_input.npy"))
        o = palm(x)
        reg, sc = o["Identity"], o["Identity_1"]
        ours_reg, ours_sc = np.load(os.path.join(d, "palm_regressors.npy")), np.load(os.path.join(d, "palm_scores.npy"))
        e_reg, e_sc = float(np.abs(reg - ours_reg).max()), float(np.abs(sc - ours_sc).max())
        fixture[f"palm_regressors_{n}"], fixture[f"palm_scores_{n}"] = reg, sc
        row = {"dir": d, "palm_regressors": e_reg, "palm_scores": e_sc, "landmarks": []}
        worst = max(worst, e_reg, e_sc)
        for f in sorted(glob.glob(os.path.join(d, "landmark_input_*.npy"))):
            k = f.rsplit("_", 1)[1].split(".")[0]
            o = lm(np.load(f))
            ref = np.concatenate([o["Identity"].ravel(), o["Identity_1"].ravel(), o["Identity_2"].ravel(), o["Identity_3"].ravel()])
            ours = np.load(os.path.join(d, f"landmark_output_{k}.npy"))
            e = float(np.abs(ref - ours).max())
            worst = max(worst, e)
            fixture[f"landmark_{n}_{k}"] = ref
            row["landmarks"].append({"hand": int(k), "max_abs_diff": e, "presence": float(ref[63]), "handedness": float(ref[64])})
        report.append(row)
        rp = os.path.join(d, "regions.json")
        if os.path.exists(rp):
            fixture[f"regions_{n}"] = np.array(json.load(open(rp)), dtype=np.float64)
    print(json.dumps({"runtime": "ai-edge-litert", "worst_max_abs_diff": worst, "within_1e-3": worst <= 1e-3, "dirs": report}, indent=1))
    if a.write:
        np.savez(a.write, **fixture)
    sys.exit(0 if worst <= 1e-3 else 1)


if __name__ == "__main__":
    main()
