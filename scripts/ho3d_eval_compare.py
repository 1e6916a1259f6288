#!/usr/bin/env python3
"""Checks `wildhand eval --dataset ho3d` against the official HO3D evaluator's definitions
(eval.py of shreyashampali/ho3d), re-implemented here in numpy: no alignment,
scale-translation alignment (`align_sc_tr`), Procrustes alignment with scale, the mesh
scored only when the first predicted mesh has the truth's size, F-scores of the unaligned
and aligned meshes. The FreiHAND helpers (alignment, F-score, measures) come from
freihand_eval_compare.py beside this script. Random fixtures in HO3D's layout with
similarity-transformed, noisy and reflected predictions, once with MANO-sized meshes and
once with smaller ones. Prints the largest difference per key; exits 1 above 1e-6.

    python3 scripts/ho3d_eval_compare.py [--wildhand target/release/wildhand] [--samples 30]
"""
import argparse, json, os, subprocess, sys, tempfile
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from freihand_eval_compare import align_by_trafo, align_w_scale, fscore, measures, rotation  # noqa: E402


def align_sc_tr(mtx1, mtx2):
    pred = mtx2.copy()
    s = np.sqrt(np.sum(np.square(pred[4] - pred[0])))
    if s > 0:
        pred = pred / s
    pred = pred * np.sqrt(np.sum(np.square(mtx1[4] - mtx1[0])))
    return pred - pred[0:1, :] + mtx1[0:1, :]


def reference(xyz, verts, xyz_p, verts_p):
    n = len(xyz)
    keys = [[[] for _ in range(21)] for _ in range(3)]
    mano = len(verts_p[0]) == len(verts[0])
    m = [[] for _ in range(len(verts[0]))]
    ma = [[] for _ in range(len(verts[0]))]
    f = {"f_score_5": [], "f_al_score_5": [], "f_score_15": [], "f_al_score_15": []}
    for i in range(n):
        x, v, xp, vp = map(np.array, (xyz[i], verts[i], xyz_p[i], verts_p[i]))
        for table, pred in zip(keys, (xp, align_sc_tr(x, xp), align_w_scale(x, xp))):
            for j, e in enumerate(np.linalg.norm(x - pred, axis=1)):
                table[j].append(e)
        va = align_w_scale(v, vp) if mano else align_by_trafo(vp, align_w_scale(x, xp, True))
        if mano:
            for j, e in enumerate(np.linalg.norm(v - vp, axis=1)): m[j].append(e)
            for j, e in enumerate(np.linalg.norm(v - va, axis=1)): ma[j].append(e)
        for t, name in ((0.005, "5"), (0.015, "15")):
            f["f_score_" + name].append(fscore(v, vp, t))
            f["f_al_score_" + name].append(fscore(v, va, t))
    (a, aa), (st, sta), (pa, paa) = (measures(k) for k in keys)
    out = {"xyz_mean3d": a * 100, "xyz_auc3d": aa, "xyz_procrustes_al_mean3d": pa * 100, "xyz_procrustes_al_auc3d": paa,
           "xyz_scale_trans_al_mean3d": st * 100, "xyz_scale_trans_al_auc3d": sta}
    if mano:
        (c, ca), (d, da) = measures(m), measures(ma)
        out.update({"mesh_mean3d": c * 100, "mesh_auc3d": ca, "mesh_al_mean3d": d * 100, "mesh_al_auc3d": da})
    else:
        out.update({"mesh_mean3d": -1.0, "mesh_auc3d": -1.0, "mesh_al_mean3d": -1.0, "mesh_al_auc3d": -1.0})
    out.update({k: float(np.mean(v)) for k, v in f.items()})
    return out


def run(wildhand, n, seed, nverts):
    rng = np.random.default_rng(seed)
    d = tempfile.mkdtemp(prefix="wildhand-ho3d-")
    # OpenGL's frame: in front of the camera, z < 0.
    xyz = [rng.uniform([-0.08, -0.08, -0.6], [0.08, 0.08, -0.4], size=(21, 3)) for _ in range(n)]
    verts = [rng.uniform([-0.08, -0.08, -0.6], [0.08, 0.08, -0.4], size=(778, 3)) for _ in range(n)]
    xyz_p, verts_p = [], []
    for i in range(n):
        r = rotation(rng)
        if i % 5 == 0:
            r[0] = -r[0]  # a reflection
        s, t = rng.uniform(0.6, 1.4), rng.normal(scale=0.05, size=3)
        xyz_p.append((xyz[i] @ r.T) * s + t + rng.normal(scale=0.004, size=(21, 3)))
        verts_p.append(((verts[i] @ r.T) * s + t + rng.normal(scale=0.004, size=(778, 3)))[:nverts])
    for name, v in (("evaluation_xyz.json", xyz), ("evaluation_verts.json", verts)):
        with open(os.path.join(d, name), "w") as fh:
            json.dump([x.tolist() for x in v], fh)
    pred = os.path.join(d, "pred.json")
    with open(pred, "w") as fh:
        json.dump([[x.tolist() for x in xyz_p], [x.tolist() for x in verts_p]], fh)
    out = os.path.join(d, "out")
    subprocess.run([wildhand, "eval", "--dataset", "ho3d", "--root", d, "--predictions", pred, "--out", out, "--json"], check=True, stdout=subprocess.DEVNULL)
    return json.load(open(os.path.join(out, "ho3d.json"))), reference(xyz, verts, xyz_p, verts_p)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--wildhand", default="target/release/wildhand")
    ap.add_argument("--samples", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    worst = 0.0
    for nverts in (778, 700):
        ours, ref = run(a.wildhand, a.samples, a.seed + nverts, nverts)
        print(f"meshes of {nverts} vertices, {a.samples} samples:")
        for key, want in ref.items():
            diff = abs(ours[key] - want)
            worst = max(worst, diff)
            print(f"  {key:26s} ours {ours[key]:.9f}  numpy {want:.9f}  |diff| {diff:.2e}")
    print(f"largest difference {worst:.2e}" + (" (scipy)" if "scipy" in sys.modules else " (numpy's SVD for scipy's formula)"))
    sys.exit(0 if worst <= 1e-6 else 1)


if __name__ == "__main__":
    main()
