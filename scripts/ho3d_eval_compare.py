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
import json, os, subprocess, sys, tempfile
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from freihand_eval_compare import align_by_trafo, align_w_scale, compare, fixture, fscore, measures, write_json  # noqa: E402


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


def run(wildhand, n, seed, nverts, true_verts=778):
    d = tempfile.mkdtemp(prefix="wildhand-ho3d-")
    # OpenGL's frame: in front of the camera, z < 0.
    xyz, verts, xyz_p, verts_p = fixture(n, seed, nverts, (-0.6, -0.4), true_verts)
    write_json(d, "evaluation_xyz.json", [x.tolist() for x in xyz])
    write_json(d, "evaluation_verts.json", [x.tolist() for x in verts])
    pred = write_json(d, "pred.json", [[x.tolist() for x in xyz_p], [x.tolist() for x in verts_p]])
    out = os.path.join(d, "out")
    subprocess.run([wildhand, "eval", "--dataset", "ho3d", "--root", d, "--predictions", pred, "--out", out, "--json"], check=True, stdout=subprocess.DEVNULL)
    return json.load(open(os.path.join(out, "ho3d.json"))), reference(xyz, verts, xyz_p, verts_p)


def main():
    compare(run)


if __name__ == "__main__":
    main()
