#!/usr/bin/env python3
"""The 2D fit's speed reference: the same objective solved by scipy.optimize.least_squares
(numpy forward of the exported model, 2-point finite-difference Jacobian, one hypothesis
from the same start as wildhand's), timed on the same synthetic cases as
`wildhand bench fit2d`, and the ratio printed.

usage: python3 scripts/fit2d_scipy.py [--cases 50]      (needs numpy and scipy)
"""
import json
import os
import subprocess
import sys
import time

import numpy as np
from scipy.optimize import least_squares

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WH = [os.path.join(ROOT, "target", "release", "wildhand")]
OPENPOSE = [0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20]  # into [16 joints, 5 tips]


def rodrigues(r):
    th = np.linalg.norm(r)
    if th < 1e-12:
        return np.eye(3)
    k = r / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


class Model:
    def __init__(self, path):
        d = np.load(path)
        self.v = d["v_template"]
        self.sd = d["shapedirs"]
        self.pd = d["posedirs"]
        self.jr = d["J_regressor"]
        self.w = d["weights"]
        self.parents = d["kintree_table"][0].astype(np.int64)
        self.comps = d["hands_components"]
        self.mean = d["hands_mean"]
        self.tips = d["fingertips"]

    def keypoints(self, betas, pca):
        vs = self.v + self.sd @ betas
        J = self.jr @ vs
        pose = np.concatenate([np.zeros(3), self.mean + pca @ self.comps[: len(pca)]]).reshape(16, 3)
        R = [rodrigues(p) for p in pose]
        feat = np.concatenate([(R[k] - np.eye(3)).ravel() for k in range(1, 16)])
        vt = vs[self.tips] + self.pd[self.tips] @ feat
        G = [None] * 16
        for k in range(16):
            p = self.parents[k]
            t = J[k] if k == 0 else J[k] - J[p]
            L = np.eye(4)
            L[:3, :3], L[:3, 3] = R[k], t
            G[k] = L if k == 0 else G[p] @ L
        joints = np.array([g[:3, 3] for g in G])
        A = np.array([np.hstack([g[:3, :3], (g[:3, 3] - g[:3, :3] @ J[k])[:, None]]) for k, g in enumerate(G)])
        T = np.einsum("vk,kij->vij", self.w[self.tips], A)
        tips = np.einsum("vij,vj->vi", T[:, :, :3], vt) + T[:, :, 3]
        return np.vstack([joints, tips])[OPENPOSE]


def residuals(x, m, obs, w):
    R = rodrigues(x[:3])
    X = m.keypoints(x[6:16], x[16:26]) @ R.T
    u = np.exp(x[5]) * X[:, :2] + x[3:5]
    r = (np.sqrt(w)[:, None] * (u - obs)).ravel()
    return np.concatenate([r, 100.0 * x[6:16], x[16:26]])


def start(m, obs, w):
    X = m.keypoints(np.zeros(10), np.zeros(10))
    cx, cp = (w[:, None] * obs).sum(0) / w.sum(), (w[:, None] * X[:, :2]).sum(0) / w.sum()
    s = np.sqrt((w[:, None] * (obs - cx) ** 2).sum() / (w[:, None] * (X[:, :2] - cp) ** 2).sum())
    x = np.zeros(26)
    x[3:5], x[5] = cx - s * cp, np.log(s)
    return x


def main():
    n = int(sys.argv[sys.argv.index("--cases") + 1]) if "--cases" in sys.argv else 50
    subprocess.run(["cargo", "build", "-q", "--release", "-p", "wildhand"], check=True, cwd=ROOT)
    tmp = os.path.join(ROOT, "target", "fit2d_scipy")
    os.makedirs(tmp, exist_ok=True)
    npz, cases = os.path.join(tmp, "model.npz"), os.path.join(tmp, "cases.jsonl")
    subprocess.run(WH + ["model", "export", "--out", npz], check=True, stdout=subprocess.DEVNULL)
    out = subprocess.run(WH + ["bench", "fit2d", "--cases", str(n), "--hypotheses", "1", "--json", "--cases-out", cases], check=True, capture_output=True, text=True).stdout
    ours = json.loads(out.strip().splitlines()[-1])
    m = Model(npz)
    objs, t0 = [], time.perf_counter()
    for line in open(cases):
        c = json.loads(line)
        obs, w = np.array(c["joints2d"]), np.array(c["visible"], dtype=float)
        r = least_squares(residuals, start(m, obs, w), args=(m, obs, w))
        objs.append(2 * r.cost)
    dt = (time.perf_counter() - t0) / n
    print(f"scipy least_squares (trf, 2-point Jacobian), 1 hypothesis: {1 / dt:.2f} fits/s, mean objective {np.mean(objs):.1f}")
    print(f"wildhand dogleg (analytic Jacobian), 1 hypothesis, 1 core: {ours['fits_per_s_one_core']:.1f} fits/s, mean objective {ours['mean_objective']:.1f}")
    print(f"ratio: {ours['fits_per_s_one_core'] * dt:.0f}x")


if __name__ == "__main__":
    main()
