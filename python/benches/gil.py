"""How freely Python runs beside a long call: the rate that python/tests used to assert
(a test that timed it flaked on a loaded host; the test now shows the release with a
handshake). Run against an installed package:

    python python/benches/gil.py [path/to/crop_1.json]

Prints the spins per second of a Python loop while `fit2d(..., init="search",
hypotheses=256)` runs in another thread. Held, the GIL lets the loop run only at the
interpreter's switch points (every 5 ms); released, it spins freely through the fit
(more than 10,000 spins per second on a development laptop).
"""
import json
import os
import sys
import threading
import time

import numpy as np

import wildhand

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main():
    path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(ROOT), "shared", "reference", "wild", "crop_1.json")
    a = json.load(open(path))
    pts = np.asarray(a["hand_pts"], dtype=float)[:, :2]
    wildhand.fit2d(pts, init="search", hypotheses=64)  # warm
    ticks, done = 0, threading.Event()

    def work():
        wildhand.fit2d(pts, init="search", hypotheses=256)
        done.set()

    t = threading.Thread(target=work)
    start = time.perf_counter()
    t.start()
    while not done.is_set():
        ticks += 1
    t.join()
    elapsed = time.perf_counter() - start
    print(f"{ticks} spins in {elapsed:.3f} s: {ticks / elapsed:.0f} per second beside fit2d")


if __name__ == "__main__":
    main()
