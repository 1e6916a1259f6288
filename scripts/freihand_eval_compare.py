#!/usr/bin/env python3
"""Checks `wildhand eval --dataset freihand` against the official FreiHAND evaluator's
definitions, re-implemented here in numpy (scipy's orthogonal_procrustes when scipy is
installed, else its formula: R = U V^T of svd(A^T B), scale = sum of singular values;
open3d's nearest-neighbour distances by brute force). Random fixtures in FreiHAND's layout,
with similarity-transformed and noisy predictions, a reflected one, a run whose predicted
meshes have fewer vertices than the truth's (not MANO's shape: mesh errors -1), and one of
the built-in hand's 804-vertex meshes on both sides (MANO's shape by the official rule,
which compares the counts). Prints the largest difference per key; exits 1 above 1e-6.

    python3 scripts/freihand_eval_compare.py [--wildhand target/release/wildhand] [--samples 30]
"""
import argparse, json, os, subprocess, sys, tempfile
import numpy as np

try:
    from scipy.linalg import orthogonal_procrustes
except ImportError:
    def orthogonal_procrustes(a, b):
        u, w, vt = np.linalg.svd(b.T.dot(a).T)
        return u.dot(vt), w.sum()


def align_w_scale(mtx1, mtx2, return_trafo=False):
    t1 = mtx1.mean(0); t2 = mtx2.mean(0)
    a = mtx1 - t1; b = mtx2 - t2
    s1 = np.linalg.norm(a) + 1e-8; a = a / s1
    s2 = np.linalg.norm(b) + 1e-8; b = b / s2
    r, s = orthogonal_procrustes(a, b)
    out = np.dot(b, r.T) * s * s1 + t1
    return (r, s, s1, t1 - t2) if return_trafo else out


def align_by_trafo(mtx, trafo):
    t2 = mtx.mean(0)
    r, s, s1, t1 = trafo
    return np.dot(mtx - t2, r.T) * s * s1 + t1 + t2


def fscore(gt, pr, th):
    d = np.sqrt(((gt[:, None, :] - pr[None, :, :]) ** 2).sum(-1))
    d1 = d.min(1)  # each true point to the prediction
    d2 = d.min(0)  # each predicted point to the truth
    recall = float((d2 < th).sum()) / len(d2)
    precision = float((d1 < th).sum()) / len(d1)
    return 2 * recall * precision / (recall + precision) if recall + precision > 0 else 0.0


def measures(per_point, lo=0.0, hi=0.05, steps=100):
    th = np.linspace(lo, hi, steps)
    norm = np.trapezoid(np.ones_like(th), th) if hasattr(np, "trapezoid") else np.trapz(np.ones_like(th), th)
    trapz = np.trapezoid if hasattr(np, "trapezoid") else np.trapz
    means, aucs = [], []
    for d in per_point:
        d = np.array(d)
        means.append(d.mean())
        aucs.append(trapz(np.array([(d <= t).mean() for t in th]), th) / norm)
    return np.mean(means), np.mean(aucs)


def reference(xyz, verts, xyz_p, verts_p):
    n = len(xyz)
    k = [[] for _ in range(21)]; ka = [[] for _ in range(21)]
    m = [[] for _ in range(len(verts[0]))]; ma = [[] for _ in range(len(verts[0]))]
    f5, f15 = [], []
    # The official rule: the shape is MANO's when the first predicted mesh has the ground
    # truth's vertex count; otherwise the mesh errors are -1.
    shape_is_mano = len(verts_p[0]) == len(verts[0])
    for i in range(n):
        x, v, xp, vp = map(np.array, (xyz[i], verts[i], xyz_p[i], verts_p[i]))
        for j, e in enumerate(np.linalg.norm(x - xp, axis=1)): k[j].append(e)
        xa = align_w_scale(x, xp)
        va = align_w_scale(v, vp) if shape_is_mano else align_by_trafo(vp, align_w_scale(x, xp, True))
        for j, e in enumerate(np.linalg.norm(x - xa, axis=1)): ka[j].append(e)
        if shape_is_mano:
            for j, e in enumerate(np.linalg.norm(v - vp, axis=1)): m[j].append(e)
            for j, e in enumerate(np.linalg.norm(v - va, axis=1)): ma[j].append(e)
        f5.append(fscore(v, va, 0.005)); f15.append(fscore(v, va, 0.015))
    (a, aa), (b, ba) = measures(k), measures(ka)
    (c, ca), (d, da) = (measures(m), measures(ma)) if shape_is_mano else ((-1.0, -1.0), (-1.0, -1.0))
    return {"xyz_mean3d_cm": a * 100, "xyz_auc3d": aa, "xyz_al_mean3d_cm": b * 100, "xyz_al_auc3d": ba,
            "mesh_mean3d_cm": c * 100, "mesh_auc3d": ca, "mesh_al_mean3d_cm": d * 100, "mesh_al_auc3d": da,
            "f_score_5mm": np.mean(f5), "f_score_15mm": np.mean(f15), "pa_mpjpe_mm": b * 1000, "pa_mpvpe_mm": d * 1000 if shape_is_mano else None}


def rotation(rng):
    q = rng.normal(size=4); q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def fixture(n, seed, nverts, z, true_verts=778):
    """n random samples with z in `z` (metres): true keypoints and `true_verts`-vertex
    meshes, and predictions that are each a similarity transform of the truth (every fifth
    a reflection) plus 4 mm of noise, the meshes cut to `nverts` vertices."""
    rng = np.random.default_rng(seed)
    lo, hi = [-0.08, -0.08, z[0]], [0.08, 0.08, z[1]]
    xyz = [rng.uniform(lo, hi, size=(21, 3)) for _ in range(n)]
    verts = [rng.uniform(lo, hi, size=(true_verts, 3)) for _ in range(n)]
    xyz_p, verts_p = [], []
    for i in range(n):
        r = rotation(rng)
        if i % 5 == 0:
            r[0] = -r[0]  # a reflection
        s, t = rng.uniform(0.6, 1.4), rng.normal(scale=0.05, size=3)
        xyz_p.append((xyz[i] @ r.T) * s + t + rng.normal(scale=0.004, size=(21, 3)))
        verts_p.append(((verts[i] @ r.T) * s + t + rng.normal(scale=0.004, size=(true_verts, 3)))[:nverts])
    return xyz, verts, xyz_p, verts_p


def write_json(d, name, v):
    with open(os.path.join(d, name), "w") as f:
        json.dump(v, f)
    return os.path.join(d, name)


def run(wildhand, n, seed, nverts, true_verts=778):
    d = tempfile.mkdtemp(prefix="wildhand-freihand-")
    xyz, verts, xyz_p, verts_p = fixture(n, seed, nverts, (0.4, 0.6), true_verts)
    K = [[[500.0, 0, 112], [0, 500.0, 112], [0, 0, 1]] for _ in range(n)]
    write_json(d, "training_K.json", K)
    write_json(d, "training_xyz.json", [x.tolist() for x in xyz])
    write_json(d, "training_verts.json", [x.tolist() for x in verts])
    pred = write_json(d, "pred.json", [[x.tolist() for x in xyz_p], [x.tolist() for x in verts_p]])
    out = os.path.join(d, "out")
    subprocess.run([wildhand, "eval", "--dataset", "freihand", "--root", d, "--split", "train", "--predictions", pred, "--out", out, "--json"], check=True, stdout=subprocess.DEVNULL)
    ours = json.load(open(os.path.join(out, "freihand.json")))
    return ours, reference(xyz, verts, xyz_p, verts_p)


def compare(run):
    """Runs `run(wildhand, samples, seed, nverts, true_verts)` for MANO-sized, 700-vertex and
    804-vertex meshes, prints each key's difference and exits 1 above 1e-6."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--wildhand", default="target/release/wildhand")
    ap.add_argument("--samples", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    worst = 0.0
    # MANO's meshes, meshes cut short (not MANO's shape), and a data set of the built-in
    # hand's 804-vertex meshes predicted with as many (MANO's shape by the official rule).
    for nverts, true_verts in ((778, 778), (700, 778), (804, 804)):
        ours, ref = run(a.wildhand, a.samples, a.seed + nverts, nverts, true_verts)
        print(f"predicted meshes of {nverts} vertices against {true_verts}, {a.samples} samples:")
        for key, want in ref.items():
            if want is None or ours[key] is None:
                diff = 0.0 if want is None and ours[key] is None else float("inf")
                print(f"  {key:26s} ours {ours[key]}  numpy {want}")
                worst = max(worst, diff)
                continue
            diff = abs(ours[key] - want)
            worst = max(worst, diff)
            print(f"  {key:26s} ours {ours[key]:.9f}  numpy {want:.9f}  |diff| {diff:.2e}")
    print(f"largest difference {worst:.2e}" + (" (scipy)" if "scipy" in sys.modules else " (numpy's SVD for scipy's formula)"))
    sys.exit(0 if worst <= 1e-6 else 1)


def main():
    compare(run)


if __name__ == "__main__":
    main()
