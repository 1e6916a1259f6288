#!/usr/bin/env python3
"""Time smplx's MANO forward (PyTorch, CPU, 2 threads) on the built-in model and print the
ratio against wildhand's criterion figures from the same machine.

usage: python3 scripts/bench_smplx.py [--skip-cargo]

Runs `cargo bench -p wildhand-model --bench forward` first (unless --skip-cargo), exports the
built-in model, then times smplx at batch 1 and 1024 in float32 and float64 with the same
configuration (10 PCA components, hands_mean added). Needs: pip install smplx torch scipy.
"""
import json
import os
import pickle
import subprocess
import sys
import time

import numpy as np
import scipy.sparse
import torch

import smplx

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def export_pkl(tmp):
    npz = os.path.join(tmp, "MANO_RIGHT.npz")
    subprocess.run(["cargo", "run", "-q", "--release", "-p", "wildhand", "--", "model", "export", "--out", npz], check=True, cwd=ROOT)
    d = dict(np.load(npz))
    d["J_regressor"] = scipy.sparse.csc_matrix(d["J_regressor"])
    pkl = os.path.join(tmp, "MANO_RIGHT.pkl")
    with open(pkl, "wb") as f:
        pickle.dump(d, f, protocol=2)
    return pkl


def time_smplx(pkl, batch, dtype, reps):
    m = smplx.MANO(model_path=pkl, is_rhand=True, use_pca=True, num_pca_comps=10, flat_hand_mean=False, batch_size=batch, dtype=dtype)
    g = torch.Generator().manual_seed(0)
    betas = torch.randn(batch, 10, generator=g, dtype=dtype)
    pose = torch.randn(batch, 10, generator=g, dtype=dtype)
    orient = torch.randn(batch, 3, generator=g, dtype=dtype)
    with torch.no_grad():
        for _ in range(3):
            m(betas=betas, hand_pose=pose, global_orient=orient)
        best = []
        for _ in range(reps):
            t = time.perf_counter()
            m(betas=betas, hand_pose=pose, global_orient=orient)
            best.append(time.perf_counter() - t)
    best.sort()
    return best[len(best) // 2]


def criterion(name):
    p = os.path.join(ROOT, "target", "criterion", name, "new", "estimates.json")
    with open(p) as f:
        return json.load(f)["median"]["point_estimate"] * 1e-9


def main():
    torch.set_num_threads(2)
    if "--skip-cargo" not in sys.argv:
        subprocess.run(["cargo", "bench", "-q", "-p", "wildhand-model", "--bench", "forward"], check=True, cwd=ROOT)
    tmp = os.path.join(ROOT, "target", "bench_smplx")
    os.makedirs(tmp, exist_ok=True)
    pkl = export_pkl(tmp)
    print(f"torch {torch.__version__}, smplx, {torch.get_num_threads()} threads; wildhand from target/criterion")
    print(f"{'case':<22}{'smplx':>12}{'wildhand':>12}{'ratio':>9}")
    for dtype, name in [(torch.float32, "f32"), (torch.float64, "f64")]:
        for batch, reps in [(1, 200), (1024, 10)]:
            s = time_smplx(pkl, batch, dtype, reps)
            w = criterion(f"forward_builtin_{name}_b{batch}")
            print(f"{name} batch {batch:<12}{s * 1e3:>10.3f}ms{w * 1e3:>10.3f}ms{s / w:>8.1f}x")
            if name == "f32":
                # smplx multiplies dense correctives whatever they hold; this is wildhand on a
                # model whose correctives are all non-zero, as the official MANO's are.
                w = criterion(f"forward_builtin-dense_f32_b{batch}")
                print(f"{'  dense correctives':<22}{s * 1e3:>10.3f}ms{w * 1e3:>10.3f}ms{s / w:>8.1f}x")


if __name__ == "__main__":
    main()
