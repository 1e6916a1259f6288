#!/usr/bin/env python3
"""Times wildhand.HandModel's forward from Python at batch 1 and 1024, and smplx's MANO
(PyTorch, CPU) on the same built-in model in the same process when smplx and torch are
installed, interleaved, and prints the medians and their ratios.

usage: python scripts/bench_python.py [--reps 200]     (smplx: pip install smplx torch scipy)
"""
import argparse
import os
import pickle
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import wildhand

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def median_seconds(f, reps):
    f()
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def smplx_model(tmp):
    """smplx's MANO on the built-in hand: exported by the command line as a MANO-form
    pickle of plain arrays (as scripts/make_smplx_fixture.py does)."""
    try:
        import scipy.sparse
        import smplx
        import torch
    except ImportError as e:
        print(f"smplx: not installed ({e.name}); wildhand's figures alone")
        return None, None
    npz = os.path.join(tmp, "MANO_RIGHT.npz")
    binary = os.environ.get("WILDHAND_BIN", os.path.join(ROOT, "target", "release", "wildhand"))
    subprocess.run([binary, "model", "export", "--out", npz], check=True, stdout=subprocess.DEVNULL)
    d = dict(np.load(npz))
    d.pop("fingertips")
    d.pop("is_left")
    d["J_regressor"] = scipy.sparse.csc_matrix(d["J_regressor"])
    pkl = os.path.join(tmp, "MANO_RIGHT.pkl")
    with open(pkl, "wb") as f:
        pickle.dump(d, f)
    torch.set_num_threads(2)
    return smplx.MANO(tmp, is_rhand=True, use_pca=True, num_pca_comps=10, flat_hand_mean=False, batch_size=1), torch


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=200)
    a = ap.parse_args()
    ours = wildhand.HandModel()
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        theirs, torch = smplx_model(tmp)
        for b in (1, 1024):
            betas, pose, orient = rng.normal(size=(b, 10)) * 0.5, rng.normal(size=(b, 10)), rng.normal(size=(b, 3)) * 0.3
            reps = a.reps if b == 1 else max(5, a.reps // 20)
            w = median_seconds(lambda: ours(betas=betas, hand_pose=pose, global_orient=orient), reps)
            line = f"batch {b:5d}: wildhand {w * 1e3:9.3f} ms"
            if theirs is not None:
                args = {k: torch.tensor(v, dtype=torch.float32) for k, v in (("betas", betas), ("hand_pose", pose), ("global_orient", orient))}
                with torch.no_grad():
                    s = median_seconds(lambda: theirs(**args), reps)
                line += f", smplx {s * 1e3:9.3f} ms (float32, 2 threads): wildhand {s / w:.1f}x faster"
            print(line)


if __name__ == "__main__":
    sys.exit(main())
