#!/usr/bin/env python3
"""Fit the weights of a hand's side evidence (wildhand_pipeline::reconstruct::SideWeights).

Reads the per-hand `evidence` of `wildhand bench photos3d --out REPORT.json` reports (run
with the evidence's sources on: the side network, the detector's handedness, the landmark
model's depth) and fits, by logistic regression without an intercept (the two sides are
symmetric), the weights of

    log-odds(left) = w_appearance * appearance + w_handedness * ln((1 - h) / h)
                     + w_depth * (agreement of the left reading)

Prints the weights, and the share of hands each source alone and all together read right.

    python3 scripts/fit_side_weights.py seed777.json seed4242.json [--without appearance]

Standard library only (Newton's method on three weights).
"""

import argparse
import json
import math
import sys

NAMES = ["appearance", "handedness", "depth"]


def features(e):
    h = min(max(e["handedness"], 1e-4), 1 - 1e-4)
    d = 1.0 if e["detector_is_left"] else -1.0
    return [e.get("appearance") or 0.0, math.log((1 - h) / h), d * e["agreement"]]


def fit(xs, ys, keep, ridge=1e-3, steps=50):
    k = len(NAMES)
    w = [0.0] * k
    for _ in range(steps):
        g = [0.0] * k
        hess = [[0.0] * k for _ in range(k)]
        for x, y in zip(xs, ys):
            z = sum(w[i] * x[i] for i in range(k) if keep[i])
            p = 1 / (1 + math.exp(-max(min(z, 30), -30)))
            for i in range(k):
                if not keep[i]:
                    continue
                g[i] += (p - y) * x[i]
                for j in range(k):
                    if keep[j]:
                        hess[i][j] += p * (1 - p) * x[i] * x[j]
        idx = [i for i in range(k) if keep[i]]
        for i in idx:
            g[i] += ridge * w[i]
            hess[i][i] += ridge
        # Solve hess * step = g on the kept weights (Gaussian elimination).
        a = [[hess[i][j] for j in idx] + [g[i]] for i in idx]
        n = len(idx)
        for c in range(n):
            piv = max(range(c, n), key=lambda r: abs(a[r][c]))
            a[c], a[piv] = a[piv], a[c]
            if abs(a[c][c]) < 1e-12:
                continue
            for r in range(n):
                if r != c:
                    f = a[r][c] / a[c][c]
                    a[r] = [a[r][q] - f * a[c][q] for q in range(n + 1)]
        for c, i in enumerate(idx):
            if abs(a[c][c]) > 1e-12:
                w[i] -= a[c][n] / a[c][c]
    return w


def accuracy(w, xs, ys):
    right = sum((sum(a * b for a, b in zip(w, x)) > 0) == bool(y) for x, y in zip(xs, ys))
    return right / max(len(xs), 1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reports", nargs="+")
    ap.add_argument("--without", action="append", default=[], choices=NAMES)
    a = ap.parse_args()
    xs, ys = [], []
    for path in a.reports:
        try:
            with open(path) as f:
                r = json.load(f)
        except (OSError, ValueError) as e:
            sys.exit(f"{path}: {e}")
        ev = r.get("evidence")
        if not ev:
            sys.exit(f"{path}: no per-hand evidence (a `wildhand bench photos3d --out` report)")
        for e in ev:
            xs.append(features(e))
            ys.append(1 if e["is_left"] else 0)
    keep = [n not in a.without for n in NAMES]
    w = fit(xs, ys, keep)
    print(f"{len(xs)} hands from {len(a.reports)} reports")
    for i, n in enumerate(NAMES):
        alone = [0.0] * len(NAMES)
        alone[i] = 1.0
        print(f"  {n:<11} weight {w[i]:7.3f}   alone right on {100 * accuracy(alone, xs, ys):5.1f}%")
    print(f"  together: right on {100 * accuracy(w, xs, ys):5.1f}%")
    print(json.dumps(dict(zip(NAMES, [round(v, 3) for v in w]))))


if __name__ == "__main__":
    main()
