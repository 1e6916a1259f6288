#!/usr/bin/env python3
"""Google's own hand pipeline on photo-like renders, scored as `wildhand bench photos3d`
scores its landmark-world row: the peer column run by MediaPipe itself (an outside
reference only).

  wildhand synth --photo-like --count 200 --seed 9001 --backgrounds DIR --out SET
  pip install mediapipe==0.10.14 numpy pillow
  python3 scripts/photos3d_mediapipe.py SET [--json]

MediaPipe Hands (the legacy `solutions.hands` graph, static images, up to two hands, full
landmark model) runs on every image of SET's labels.jsonl. The hand whose 2D landmarks lie
nearest the truth's keypoints (mean distance under 0.3 of the true box's side, as the bench
counts a hand found) is scored against `joints3d_cam`: its side against `is_left` (its
labels assume a mirrored selfie image, so "Right" is a left hand as the photo shows it),
root-aligned error of its world landmarks in the camera's frame (MediaPipe's world axes are
the image's: x right, y down, z away), PA-MPJPE with FreiHAND's alignment (scale, rotation
or reflection, translation), the share of joint pairs at least 5 mm apart in depth whose
order is right, and the depth error relative to the wrist. MediaPipe's landmark order is
the 21-keypoint order of the labels (wrist, then thumb to little finger, base to tip)."""
import argparse, json, os, sys

import numpy as np
from PIL import Image
import mediapipe as mp


def align_w_scale(gt, pred):
    """FreiHAND's align_w_scale: pred aligned to gt by scale, rotation (reflections allowed) and translation."""
    t1, t2 = gt.mean(0), pred.mean(0)
    a, b = gt - t1, pred - t2
    s1, s2 = np.linalg.norm(a) + 1e-8, np.linalg.norm(b) + 1e-8
    a, b = a / s1, b / s2
    u, w, vt = np.linalg.svd(b.T @ a)
    r = u @ vt
    return (b @ r) * w.sum() * s1 + t1


def score(pred, truth):
    p, g = pred - pred[0], truth - truth[0]
    root = np.linalg.norm(p - g, axis=1).mean() * 1000
    pa = np.linalg.norm(align_w_scale(truth, pred) - truth, axis=1).mean() * 1000
    right = pairs = 0
    for i in range(21):
        for j in range(i + 1, 21):
            dz = truth[i, 2] - truth[j, 2]
            if abs(dz) >= 0.005:
                pairs += 1
                right += (pred[i, 2] - pred[j, 2]) * dz > 0
    depth = np.abs(p[:, 2] - g[:, 2]).mean() * 1000
    return root, pa, right / pairs if pairs else 1.0, depth


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("set")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    lines = [json.loads(l) for l in open(os.path.join(a.set, "labels.jsonl"))]
    rows, left = [], 0
    with mp.solutions.hands.Hands(static_image_mode=True, max_num_hands=2, model_complexity=1, min_detection_confidence=0.5) as hands:
        for l in lines:
            left += bool(l["is_left"])
            img = np.asarray(Image.open(os.path.join(a.set, l["image"])).convert("RGB"))
            h, w = img.shape[:2]
            out = hands.process(img)
            if not out.multi_hand_landmarks:
                continue
            g2 = np.array(l["joints2d"])
            side = max(np.ptp(g2[:, 0]), np.ptp(g2[:, 1]))
            best = None
            for k, lm in enumerate(out.multi_hand_landmarks):
                p2 = np.array([[q.x * w, q.y * h] for q in lm.landmark])
                d = np.linalg.norm(p2 - g2, axis=1).mean()
                if d < 0.3 * side and (best is None or d < best[0]):
                    best = (d, k)
            if best is None:
                continue
            k = best[1]
            world = np.array([[q.x, q.y, q.z] for q in out.multi_hand_world_landmarks[k].landmark])
            label = out.multi_handedness[k].classification[0].label
            is_left = label == "Right"
            rows.append((is_left == bool(l["is_left"]),) + score(world, np.array(l["joints3d_cam"])))
    r = np.array(rows, dtype=float) if rows else np.zeros((0, 5))
    report = {
        "renders": len(lines),
        "left": left,
        "found": len(rows),
        "side_accuracy": float(r[:, 0].mean()) if rows else None,
        "root_mm_median": float(np.median(r[:, 1])) if rows else None,
        "root_mm_mean": float(r[:, 1].mean()) if rows else None,
        "pa_mpjpe_mm": float(r[:, 2].mean()) if rows else None,
        "depth_order": float(r[:, 3].mean()) if rows else None,
        "depth_mm": float(r[:, 4].mean()) if rows else None,
    }
    if a.json:
        print(json.dumps(report))
    else:
        print(
            "mediapipe: found {found} of {renders} renders ({left} left); side right {:.1%}; root-aligned median {:.1f} mm, mean {:.1f}; "
            "PA-MPJPE {:.1f} mm; depth order {:.3f}; depth error {:.1f} mm".format(
                report["side_accuracy"] or 0, report["root_mm_median"] or 0, report["root_mm_mean"] or 0, report["pa_mpjpe_mm"] or 0, report["depth_order"] or 0, report["depth_mm"] or 0, **report
            )
        )


if __name__ == "__main__":
    sys.exit(main())
