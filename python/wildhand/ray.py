"""Whole data sets on Ray: the photo job in Ray's workers, on one machine or a cluster.

    import ray, wildhand.ray
    ray.init()                                   # or ray.init(address="ray://head:10001")
    summary = wildhand.ray.reconstruct(paths, "out")   # out/<stem>/hands.json per photo

or, inside a Ray Data pipeline:

    ds = ray.data.from_items([{"path": p} for p in paths])
    ds = ds.map_batches(wildhand.ray.Reconstructor, concurrency=4, batch_size=8)

The extension module cannot be pickled, so each worker imports it and reads the models
itself, once per process. Every file is written through a temporary file and a rename, so
a worker killed in the middle leaves no half-written file, and the task Ray retries in its
place writes the same bytes again. Ray comes with the `ray` extra: `pip install
"./python[ray]"`.
"""
import os
from typing import Any, Dict, List, Optional, Sequence

__all__ = ["Reconstructor", "reconstruct"]


class Reconstructor:
    """A callable class for `ray.data.Dataset.map_batches`: a batch with a `path` column
    (photo paths) or a `bytes` column (JPEG or PNG files' bytes) in, one row per photo out:
    `scene` (hands.json's text), `hands` (how many) and `error` (empty, or why the photo
    could not be read). Keyword arguments are `wildhand.reconstruct`'s options."""

    def __init__(self, **options: Any):
        import wildhand  # inside the actor: the extension module is not sent over the wire

        self._reconstruct = wildhand.reconstruct
        self._options = options

    def __call__(self, batch: Dict[str, Any]) -> Dict[str, List[Any]]:
        column = "path" if "path" in batch else "bytes" if "bytes" in batch else None
        if column is None:
            raise ValueError(f"the batch needs a 'path' or a 'bytes' column, not {sorted(batch)}")
        out: Dict[str, List[Any]] = {"scene": [], "hands": [], "error": []}
        if column == "path":
            out["path"] = []
        for item in batch[column]:
            image = str(item) if column == "path" else bytes(item)
            try:
                scene = self._reconstruct(image, **self._options)
                out["scene"].append(scene.json)
                out["hands"].append(len(scene))
                out["error"].append("")
            except (ValueError, OSError) as e:
                out["scene"].append("")
                out["hands"].append(0)
                out["error"].append(str(e))
            if column == "path":
                out["path"].append(image)
        return out


def _write_atomic(path: str, text: str) -> None:
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = os.path.join(os.path.dirname(path), f".{os.path.basename(path)}.tmp{os.getpid()}")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _chunk(paths: Sequence[str], out_dir: str, options: Dict[str, Any]) -> List[Dict[str, Any]]:
    """Reconstructs `paths` into `out_dir`/<stem>/hands.json; one row per photo."""
    import wildhand

    rows = []
    for p in paths:
        stem = os.path.splitext(os.path.basename(p))[0]
        try:
            scene = wildhand.reconstruct(p, **options)
            _write_atomic(os.path.join(out_dir, stem, "hands.json"), scene.json)
            rows.append({"path": p, "hands": len(scene), "error": ""})
        except (ValueError, OSError) as e:
            rows.append({"path": p, "hands": 0, "error": str(e)})
    return rows


def reconstruct(paths: Sequence[Any], out_dir: Any, concurrency: Optional[int] = None, chunk: int = 8, **options: Any) -> Dict[str, Any]:
    """Every photo of `paths` reconstructed in Ray's workers into `out_dir`, laid out as
    `wildhand reconstruct DIR --out OUT` lays out hands.json (`<stem>/hands.json`, the same
    bytes for the same path). `concurrency` tasks run at once (default: the cluster's CPUs);
    each takes `chunk` photos, and a task whose worker dies is run again (Ray retries it).
    Starts a local Ray when none is running. Returns a summary: `photos`, `hands`,
    `failed` (path and error of each photo that could not be read) and `out`."""
    import ray

    paths = [os.fspath(p) for p in paths]
    out_dir = os.fspath(out_dir)
    stems = [os.path.splitext(os.path.basename(p))[0] for p in paths]
    if len(set(stems)) != len(stems):
        dup = sorted({s for s in stems if stems.count(s) > 1})
        raise ValueError(f"two photos would share a folder: {dup[:5]} (their names without extension must differ)")
    if chunk < 1:
        raise ValueError(f"chunk must be at least 1, not {chunk}")
    if not ray.is_initialized():
        ray.init()
    if concurrency is None:
        concurrency = max(1, int(ray.cluster_resources().get("CPU", 1)))
    if concurrency < 1:
        raise ValueError(f"concurrency must be at least 1, not {concurrency}")
    task = ray.remote(max_retries=5)(_chunk)
    chunks = [paths[i : i + chunk] for i in range(0, len(paths), chunk)]
    pending, rows = [], []
    for c in chunks:
        if len(pending) >= concurrency:
            done, pending = ray.wait(pending, num_returns=1)
            rows.extend(r for d in ray.get(done) for r in d)
        pending.append(task.remote(c, out_dir, options))
    rows.extend(r for d in ray.get(pending) for r in d)
    # A worker killed between its write and its rename leaves its temporary file behind.
    for stem in set(stems):
        d = os.path.join(out_dir, stem)
        if os.path.isdir(d):
            for n in os.listdir(d):
                if n.startswith(".hands.json.tmp"):
                    os.remove(os.path.join(d, n))
    failed = [{"path": r["path"], "error": r["error"]} for r in rows if r["error"]]
    return {"photos": len(paths), "hands": sum(r["hands"] for r in rows), "failed": failed, "out": out_dir}
