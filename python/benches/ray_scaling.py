"""wildhand.ray's throughput on 2 workers against 1, on the same photos, in one run
(medians of `--runs` runs each). Run against an installed package with the ray extra:

    python python/benches/ray_scaling.py PHOTO_DIR [--runs 3] [--chunk 4]

Prints photos per second for each worker count and their ratio.
"""
import argparse
import os
import statistics
import tempfile
import time

import ray

import wildhand.ray

ap = argparse.ArgumentParser()
ap.add_argument("photos")
ap.add_argument("--runs", type=int, default=3)
ap.add_argument("--chunk", type=int, default=4)
a = ap.parse_args()
paths = sorted(os.path.join(a.photos, n) for n in os.listdir(a.photos) if n.lower().endswith((".png", ".jpg", ".jpeg")))
ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
# One warm-up run loads the models in both workers.
with tempfile.TemporaryDirectory() as d:
    wildhand.ray.reconstruct(paths[:8], d, concurrency=2, chunk=a.chunk)
rates = {}
for workers in (1, 2):
    times = []
    for _ in range(a.runs):
        with tempfile.TemporaryDirectory() as d:
            t = time.perf_counter()
            s = wildhand.ray.reconstruct(paths, d, concurrency=workers, chunk=a.chunk)
            times.append(time.perf_counter() - t)
            assert not s["failed"], s["failed"]
    rates[workers] = len(paths) / statistics.median(times)
    print(f"{workers} worker(s): {rates[workers]:.1f} photos/s (median of {a.runs} runs over {len(paths)} photos)")
print(f"2 workers / 1: {rates[2] / rates[1]:.2f}x")
