#!/usr/bin/env python3
"""Make the smplx cross-check fixture: the built-in model, exported by `wildhand model
export` and loaded by the independent smplx package (its MANO class, reading a MANO-form
pickle of plain numpy arrays and a scipy CSC J_regressor), posed for random shapes and poses
in PCA and axis-angle form, with and without flat_hand_mean and with global_orient. The
vertices and 16 joints it returns go into crates/model/tests/fixtures/smplx_reference.npz;
crates/model/tests/smplx_fixture.rs checks `wildhand mesh`'s forward function against them.

It also writes pickle_probe.pkl, a small pickle that real Python 3 wrote (numpy arrays of
several dtypes, Fortran order, a scipy CSC matrix, protocols 2 and 4), for the pickle
reader's tests.

usage: python3 scripts/make_smplx_fixture.py     (needs: pip install smplx torch scipy)
Rerun it whenever the built-in model changes.
"""
import os
import pickle
import subprocess

import numpy as np
import scipy.sparse
import torch

import smplx

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIX = os.path.join(ROOT, "crates", "model", "tests", "fixtures")


def main():
    tmp = os.path.join(ROOT, "target", "smplx_fixture")
    os.makedirs(tmp, exist_ok=True)
    npz = os.path.join(tmp, "MANO_RIGHT.npz")
    subprocess.run(["cargo", "run", "-q", "--release", "-p", "wildhand", "--", "model", "export", "--out", npz], check=True, cwd=ROOT)
    d = dict(np.load(npz))
    tips = d.pop("fingertips")
    d.pop("is_left")
    d["J_regressor"] = scipy.sparse.csc_matrix(d["J_regressor"])
    pkl = os.path.join(tmp, "MANO_RIGHT.pkl")
    with open(pkl, "wb") as f:
        pickle.dump(d, f, protocol=2)
    rng = np.random.default_rng(2019)
    cases = [
        dict(use_pca=True, ncomps=10, flat=False),
        dict(use_pca=True, ncomps=6, flat=True),
        dict(use_pca=True, ncomps=30, flat=False),
        dict(use_pca=False, ncomps=45, flat=False),
        dict(use_pca=False, ncomps=45, flat=True),
        dict(use_pca=True, ncomps=10, flat=True),
    ]
    out = {"fingerprint": np.array([d["v_template"].sum(), d["shapedirs"].sum(), d["posedirs"].sum(), d["weights"].sum(), d["hands_components"].sum(), d["hands_mean"].sum()])}
    for k, c in enumerate(cases):
        m = smplx.MANO(model_path=pkl, is_rhand=True, use_pca=c["use_pca"], num_pca_comps=c["ncomps"], flat_hand_mean=c["flat"], dtype=torch.float64)
        betas = rng.normal(size=(1, 10))
        pose = rng.normal(size=(1, c["ncomps"])) * (1.0 if c["use_pca"] else 0.4)
        orient = rng.normal(size=(1, 3)) if k != 5 else np.zeros((1, 3))
        t = lambda a: torch.tensor(a, dtype=torch.float64)
        with torch.no_grad():
            o = m(betas=t(betas), hand_pose=t(pose), global_orient=t(orient))
        out[f"case{k}_config"] = np.array([1 if c["use_pca"] else 0, c["ncomps"], 1 if c["flat"] else 0])
        out[f"case{k}_betas"] = betas[0]
        out[f"case{k}_pose"] = pose[0]
        out[f"case{k}_orient"] = orient[0]
        out[f"case{k}_vertices"] = o.vertices[0].numpy()
        out[f"case{k}_joints"] = o.joints[0, :16].numpy()
        out[f"case{k}_tips"] = o.vertices[0, tips].numpy()
    np.savez_compressed(os.path.join(FIX, "smplx_reference.npz"), **out)
    probe = {
        "f8": np.arange(6, dtype=np.float64).reshape(2, 3) / 4,
        "f4": np.arange(4, dtype=np.float32) - 1.5,
        "i8": np.array([[-3, 4294967295]], dtype=np.int64),
        "u4": np.array([7, 8, 9], dtype=np.uint32),
        "fortran": np.asfortranarray(np.arange(6.0).reshape(2, 3)),
        "csc": scipy.sparse.csc_matrix(np.array([[0.0, 2.0, 0.0], [1.5, 0.0, -1.0]])),
        "text": "lbs",
        "number": 3,
    }
    for proto in (2, 4):
        with open(os.path.join(FIX, f"pickle_probe_p{proto}.pkl"), "wb") as f:
            pickle.dump(probe, f, protocol=proto)
    print("wrote", FIX)


if __name__ == "__main__":
    main()
