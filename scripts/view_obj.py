#!/usr/bin/env python3
"""Render OBJ meshes to one PNG (a grid of views) with matplotlib, for looking at meshes.

usage: view_obj.py OUT.png MESH.obj [MESH.obj ...]

Each mesh gets three views: from the back of the hand (+y), from the side (-z, the thumb
side) and from the palm (-y). A developer's tool; nothing depends on it.
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from mpl_toolkits.mplot3d.art3d import Poly3DCollection


def read_obj(path):
    v, f = [], []
    for line in open(path):
        p = line.split()
        if not p:
            continue
        if p[0] == "v":
            v.append([float(x) for x in p[1:4]])
        elif p[0] == "f":
            f.append([int(x.split("/")[0]) - 1 for x in p[1:4]])
    return np.array(v), np.array(f)


def main():
    out, paths = sys.argv[1], sys.argv[2:]
    views = [(0, 90, "back"), (-90, -90, "thumb side"), (0, -90, "palm")]
    fig = plt.figure(figsize=(4 * len(views), 4 * len(paths)))
    for r, path in enumerate(paths):
        v, f = read_obj(path)
        tri = v[f]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
        c = v.mean(0)
        span = (v.max(0) - v.min(0)).max() / 2
        for k, (elev, azim, name) in enumerate(views):
            ax = fig.add_subplot(len(paths), len(views), r * len(views) + k + 1, projection="3d")
            light = np.array([0.3, 0.8, 0.5])
            shade = 0.35 + 0.65 * np.clip(np.abs(n @ light / np.linalg.norm(light)), 0, 1)
            col = np.stack([0.95 * shade, 0.75 * shade, 0.62 * shade, np.ones_like(shade)], 1)
            pc = Poly3DCollection(tri, facecolors=col, edgecolors=(0, 0, 0, 0.15), linewidths=0.2)
            ax.add_collection3d(pc)
            ax.set_xlim(c[0] - span, c[0] + span)
            ax.set_ylim(c[1] - span, c[1] + span)
            ax.set_zlim(c[2] - span, c[2] + span)
            ax.view_init(elev=elev, azim=azim)
            ax.set_box_aspect((1, 1, 1))
            ax.set_axis_off()
            ax.set_title(f"{path.split('/')[-1]}: {name}", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=80)


if __name__ == "__main__":
    main()
