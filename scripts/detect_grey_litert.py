#!/usr/bin/env python3
"""Does Google's runtime (ai-edge-litert, from PyPI; an outside reference only) find the
palms wildhand's detector misses in grey photos? (issue #45, item 4)

  python3 scripts/detect_grey_litert.py --wildhand target/release/wildhand \\
      --models ~/.cache/wildhand/mediapipe-0.10.14 IMG [IMG ...]

For each photo it runs `wildhand detect --tiles 0 --dump` (MediaPipe's single pass over the
whole image), then LiteRT's palm model twice: on wildhand's own palm input
(palm_input.npy), and on an input made here without wildhand (Pillow's decode, 16-bit
samples taken to their high byte, a grey photo's one channel copied to three, the image
centred on a black square, resized bilinearly to 192 x 192, scaled to [0, 1], as
MediaPipe's ImageToTensorCalculator does for the palm model). It prints per photo the
hands wildhand found, the palm model's best score (a sigmoid; MediaPipe keeps palms over
0.5) from wildhand's interpreter and from LiteRT on both inputs, the anchors over 0.5, and
how far the two inputs differ. Needs numpy and Pillow beside ai-edge-litert."""
import argparse, json, os, subprocess, sys, tempfile
import numpy as np
from ai_edge_litert.interpreter import Interpreter
from PIL import Image


def palm_runner(models):
    it = Interpreter(model_path=os.path.join(models, "palm_detection_full.tflite"))
    it.allocate_tensors()
    ins, outs = it.get_input_details(), it.get_output_details()

    def run(x):
        it.set_tensor(ins[0]["index"], x.astype(np.float32))
        it.invoke()
        o = {d["name"]: it.get_tensor(d["index"]).copy() for d in outs}
        return o["Identity_1"].ravel()
    return run


def own_input(path, size=192):
    im = Image.open(path)
    a = np.asarray(im)
    if a.dtype == np.uint16 or a.dtype == np.int32:
        a = (a.astype(np.uint32) >> 8).astype(np.uint8)
    if a.ndim == 2:
        a = np.stack([a] * 3, axis=-1)
    a = a[:, :, :3].astype(np.uint8)
    h, w = a.shape[:2]
    side = max(h, w)
    sq = np.zeros((side, side, 3), np.uint8)
    sq[(side - h) // 2:(side - h) // 2 + h, (side - w) // 2:(side - w) // 2 + w] = a
    small = np.asarray(Image.fromarray(sq).resize((size, size), Image.BILINEAR), dtype=np.float32) / 255.0
    return small[None]


def sigmoid(x):
    return 1.0 / (1.0 + np.exp(-np.clip(x, -80, 80)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--wildhand", default="target/release/wildhand")
    ap.add_argument("--models", required=True)
    ap.add_argument("images", nargs="+")
    a = ap.parse_args()
    palm = palm_runner(a.models)
    rows = []
    for img in a.images:
        with tempfile.TemporaryDirectory() as d:
            r = subprocess.run([a.wildhand, "detect", "--image", img, "--out", os.path.join(d, "kp.json"), "--dump", d, "--models", a.models, "--tiles", "0", "--json"], capture_output=True, text=True)
            if r.returncode != 0:
                rows.append({"image": img, "error": r.stderr.strip()})
                continue
            found = json.loads(r.stdout)["hands"]
            ours_in = np.load(os.path.join(d, "palm_input.npy"))
            ours_sc = sigmoid(np.load(os.path.join(d, "palm_scores.npy")).ravel())
        lite_on_ours = sigmoid(palm(ours_in))
        mine = own_input(img)
        lite_on_own = sigmoid(palm(mine))
        rows.append({
            "image": img,
            "wildhand_hands": found,
            "wildhand_best_palm": round(float(ours_sc.max()), 4),
            "litert_best_palm_on_wildhand_input": round(float(lite_on_ours.max()), 4),
            "litert_best_palm_on_own_input": round(float(lite_on_own.max()), 4),
            "litert_anchors_over_0.5_own_input": int((lite_on_own > 0.5).sum()),
            "input_max_abs_diff": round(float(np.abs(mine - ours_in).max()), 4),
            "input_mean_abs_diff": round(float(np.abs(mine - ours_in).mean()), 5),
        })
    print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    sys.exit(main())
