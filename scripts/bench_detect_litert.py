#!/usr/bin/env python3
"""The detector's speed beside Google's runtime (ai-edge-litert from PyPI, with its XNNPACK
delegate; an outside reference only), on the same machine, in one run.

  python3 scripts/bench_detect_litert.py --wildhand target/release/wildhand \\
      --models ~/.cache/wildhand/mediapipe-0.10.14 --image ../shared/reference/wild/image_1.jpg

Each round times `wildhand bench detector` (1 and 2 threads) and then LiteRT on the same
input tensors (dumped by `wildhand detect --dump`) with 1 and 2 threads, so that a busy
machine slows both alike. Within each, the 1- and 2-thread runs alternate, so that the
machine's drift over a round does not fall on one thread count. It prints, per model, the
medians over rounds of the per-round times and of the per-round ratios (ours / LiteRT), and
each runtime's 2-thread speed-up. Beside them it prints the machine's own ceiling over the
rounds: how many times one thread's multiply-adds two threads do at once in wildhand's GEMM
kernel on data that stays in each core's cache (`kernel_gmacs` in `wildhand bench
detector --json`). On a shared host it falls well under 2 at times, and then caps what a
runtime whose kernels run near that speed can gain from its second thread."""
import argparse, json, os, statistics, subprocess, sys, tempfile, time
import numpy as np
from ai_edge_litert.interpreter import Interpreter


def litert_ms(path, x, threads, reps):
    """Median milliseconds of one invoke on an interpreter of each thread count, their
    invokes interleaved (as `wildhand bench detector` interleaves its pools)."""
    its = []
    for t in threads:
        it = Interpreter(model_path=path, num_threads=t)
        it.allocate_tensors()
        it.set_tensor(it.get_input_details()[0]["index"], x.astype(np.float32))
        for _ in range(2):
            it.invoke()
        its.append(it)
    ts = [[] for _ in its]
    for _ in range(reps):
        for it, m in zip(its, ts):
            t = time.perf_counter()
            it.invoke()
            m.append((time.perf_counter() - t) * 1e3)
    return [statistics.median(m) for m in ts]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--wildhand", required=True)
    ap.add_argument("--models", required=True)
    ap.add_argument("--image", required=True)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--reps", type=int, default=20)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        subprocess.run([a.wildhand, "detect", "--image", a.image, "--out", os.path.join(d, "kp.json"), "--dump", d, "--models", a.models, "--tiles", "0"], check=True, stdout=subprocess.DEVNULL)
        palm_x = np.load(os.path.join(d, "palm_input.npy"))
        lm_x = np.load(os.path.join(d, "landmark_input_0.npy"))
    files = {"palm": os.path.join(a.models, "palm_detection_full.tflite"), "landmark": os.path.join(a.models, "hand_landmark_full.tflite")}
    inputs = {"palm": palm_x, "landmark": lm_x}
    ours = {(m, t): [] for m in files for t in (1, 2)}
    theirs = {(m, t): [] for m in files for t in (1, 2)}
    ceiling = []
    for r in range(a.rounds):
        out = subprocess.run([a.wildhand, "bench", "detector", "--image", a.image, "--models", a.models, "--reps", str(a.reps), "--json"], check=True, capture_output=True, text=True).stdout
        rows = json.loads(out)["times"]
        for row in rows:
            ours[("palm", row["threads"])].append(row["palm_ms"])
            ours[("landmark", row["threads"])].append(row["landmark_ms"])
        gmacs = {row["threads"]: row["kernel_gmacs"] for row in rows}
        ceiling.append(gmacs[2] / gmacs[1])
        for m in files:
            for t, ms in zip((1, 2), litert_ms(files[m], inputs[m], (1, 2), a.reps)):
                theirs[(m, t)].append(ms)
        print(f"round {r + 1}/{a.rounds} done", file=sys.stderr)
    med = statistics.median
    report = {}
    for m in files:
        for t in (1, 2):
            ratios = [o / l for o, l in zip(ours[(m, t)], theirs[(m, t)])]
            report[f"{m}_{t}_threads"] = {"wildhand_ms": med(ours[(m, t)]), "litert_ms": med(theirs[(m, t)]), "ratio": med(ratios), "ratio_range": [min(ratios), max(ratios)]}
        report[f"{m}_scaling"] = {
            "wildhand": med([a1 / a2 for a1, a2 in zip(ours[(m, 1)], ours[(m, 2)])]),
            "litert": med([a1 / a2 for a1, a2 in zip(theirs[(m, 1)], theirs[(m, 2)])]),
        }
    report["machine_ceiling"] = {"median": med(ceiling), "range": [min(ceiling), max(ceiling)]}
    print(json.dumps({"rounds": a.rounds, "reps": a.reps, "image": a.image, "results": report}, indent=1))
    for m in files:
        r2, sc = report[f"{m}_2_threads"], report[f"{m}_scaling"]
        print(f"{m}: 2 threads {r2['wildhand_ms']:.2f} ms vs LiteRT {r2['litert_ms']:.2f} ms, ratio {r2['ratio']:.2f}x "
              f"(range {r2['ratio_range'][0]:.2f}-{r2['ratio_range'][1]:.2f}); 2-thread speed-up {sc['wildhand']:.2f}x vs LiteRT {sc['litert']:.2f}x")
    c = report["machine_ceiling"]
    print(f"machine: the GEMM kernel alone on cache-resident data, 2 threads against 1, {c['median']:.2f}x (range {c['range'][0]:.2f}-{c['range'][1]:.2f})")


if __name__ == "__main__":
    main()
