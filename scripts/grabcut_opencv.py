#!/usr/bin/env python3
"""GrabCut against OpenCV (opencv-python-headless), the release's own tool.

1. The two real crops in ../shared/reference/wild: IoU with the release's masks
   (crop_N_grabcut_reference.png) of wildhand's mask, and of OpenCV run here on the same seeds.
2. Synthetic images with exact masks (`wildhand synth`): IoU with the truth of wildhand's
   masks and of OpenCV's on the same seeds.
3. Time for one 320x320 crop, 5 iterations: OpenCV (median of 20) against wildhand's
   criterion figure (`cargo bench -p wildhand-seg --bench grabcut`, run first).

usage: python3 scripts/grabcut_opencv.py [--synthetic N] [--skip-cargo]
"""
import json
import os
import subprocess
import sys
import time

import cv2
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WILD = os.path.join(ROOT, "..", "shared", "reference", "wild")
WH = os.path.join(ROOT, "target", "release", "wildhand")


def iou(a, b):
    return np.logical_and(a, b).sum() / max(np.logical_or(a, b).sum(), 1)


def opencv(img, seeds):
    mask = seeds.astype(np.uint8).copy()
    bgd, fgd = np.zeros((1, 65)), np.zeros((1, 65))
    cv2.grabCut(img, mask, None, bgd, fgd, 5, cv2.GC_INIT_WITH_MASK)
    return (mask == cv2.GC_FGD) | (mask == cv2.GC_PR_FGD)


def ours(image, keypoints, out, seeds):
    subprocess.run([WH, "mask", "--image", image, "--keypoints", keypoints, "--out", out, "--seeds", seeds, "--quiet"], check=True)
    return cv2.imread(out, cv2.IMREAD_GRAYSCALE) > 127, cv2.imread(seeds, cv2.IMREAD_GRAYSCALE)


def main():
    n_syn = int(sys.argv[sys.argv.index("--synthetic") + 1]) if "--synthetic" in sys.argv else 40
    if "--skip-cargo" not in sys.argv:
        subprocess.run(["cargo", "build", "-q", "--release", "-p", "wildhand"], check=True, cwd=ROOT)
        subprocess.run(["cargo", "bench", "-q", "-p", "wildhand-seg", "--bench", "grabcut"], check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    tmp = os.path.join(ROOT, "target", "grabcut_opencv")
    os.makedirs(tmp, exist_ok=True)
    cv2.setNumThreads(2)
    print(f"OpenCV {cv2.__version__}")
    for i in range(2):
        img = cv2.imread(os.path.join(WILD, f"crop_{i}.png"))
        ref = cv2.imread(os.path.join(WILD, f"crop_{i}_grabcut_reference.png"), cv2.IMREAD_GRAYSCALE) > 127
        m, seeds = ours(os.path.join(WILD, f"crop_{i}.png"), os.path.join(WILD, f"crop_{i}.json"), f"{tmp}/m{i}.png", f"{tmp}/s{i}.png")
        print(f"crop_{i}: IoU with the release's mask: wildhand {iou(m, ref):.4f}, OpenCV here {iou(opencv(img, seeds), ref):.4f}")
    syn = os.path.join(tmp, "synth")
    subprocess.run([WH, "synth", "--out", syn, "--count", str(n_syn), "--seed", "11", "--backgrounds", os.path.join(ROOT, "..", "shared", "reference", "backgrounds"), "--quiet"], check=True)
    subprocess.run([WH, "mask", "--dataset", syn, "--out", f"{syn}/ours", "--seeds", f"{syn}/seeds", "--quiet"], check=True)
    a, b = [], []
    for n, line in enumerate(open(os.path.join(syn, "labels.jsonl"))):
        lab = json.loads(line)
        img = cv2.imread(os.path.join(syn, lab["image"]))
        truth = cv2.imread(os.path.join(syn, lab["mask"]), cv2.IMREAD_GRAYSCALE) > 127
        seeds = cv2.imread(f"{syn}/seeds/{n:06d}.png", cv2.IMREAD_GRAYSCALE)
        a.append(iou(cv2.imread(f"{syn}/ours/{n:06d}.png", cv2.IMREAD_GRAYSCALE) > 127, truth))
        b.append(iou(opencv(img, seeds), truth))
    print(f"synthetic ({n_syn} images): mean IoU with the exact mask: wildhand {np.mean(a):.4f}, OpenCV {np.mean(b):.4f}")
    img = cv2.imread(os.path.join(WILD, "crop_0.png"))
    seeds = cv2.imread(f"{tmp}/s0.png", cv2.IMREAD_GRAYSCALE)
    times = []
    for _ in range(20):
        t = time.perf_counter()
        opencv(img, seeds)
        times.append(time.perf_counter() - t)
    cvt = sorted(times)[10]
    est = json.load(open(os.path.join(ROOT, "target", "criterion", "grabcut_320px_5iter", "new", "estimates.json")))
    wt = est["median"]["point_estimate"] * 1e-9
    print(f"320x320, 5 iterations: OpenCV {cvt * 1e3:.1f} ms, wildhand {wt * 1e3:.1f} ms: wildhand takes {wt / cvt:.2f}x OpenCV's time")


if __name__ == "__main__":
    main()
