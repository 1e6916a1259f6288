"""wildhand.ray on a local Ray (2 CPUs): a folder of photo-like renders reconstructed in
Ray's workers gives, photo by photo, the bytes of `wildhand reconstruct DIR`'s hands.json,
with a worker killed in the middle (Ray runs its task again; nothing is lost, nothing is
written twice, no temporary file is left); and the Ray Data callable gives the same scenes.
Ray is the package's `ray` extra; without it these tests skip (fail under
WILDHAND_REQUIRE_RAY or WILDHAND_REQUIRE_ALL)."""
import os
import subprocess
import threading
import time

import pytest

from test_wildhand import MODELS, cli, need

ray = pytest.importorskip("ray") if not (os.environ.get("WILDHAND_REQUIRE_RAY") or os.environ.get("WILDHAND_REQUIRE_ALL")) else __import__("ray")
import wildhand  # noqa: E402
import wildhand.ray  # noqa: E402


@pytest.fixture(scope="module")
def photos(tmp_path_factory):
    need(f"detector models in {MODELS}", os.path.exists(os.path.join(MODELS, "palm_detection_full.tflite")), "WILDHAND_REQUIRE_MODELS")
    exe = cli()
    d = tmp_path_factory.mktemp("ray")
    subprocess.run([exe, "synth", "--photo-like", "--count", "48", "--size", "256", "--seed", "4711", "--out", str(d / "synth"), "--quiet"], check=True)
    images = str(d / "synth" / "images")
    subprocess.run([exe, "reconstruct", images, "--out", str(d / "cli"), "--quiet"], check=True)
    paths = sorted(os.path.join(images, n) for n in os.listdir(images))
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield d, paths
    ray.shutdown()


def test_a_folder_on_ray_is_the_command_lines_photo_by_photo_with_a_worker_killed(photos):
    d, paths = photos
    out = str(d / "ray")
    result = {}
    run = threading.Thread(target=lambda: result.update(wildhand.ray.reconstruct(paths, out, chunk=2)))
    run.start()
    # Once the first photo is written, kill every worker running a chunk.
    deadline = time.time() + 120
    while time.time() < deadline and run.is_alive() and not (os.path.isdir(out) and os.listdir(out)):
        time.sleep(0.05)
    killed = subprocess.run(["pkill", "-KILL", "-f", "ray::_chunk"]).returncode == 0
    run.join(timeout=600)
    assert not run.is_alive()
    assert killed, "no worker was running a chunk to kill"
    assert result["photos"] == 48 and result["failed"] == [], result
    for p in paths:
        stem = os.path.splitext(os.path.basename(p))[0]
        assert os.listdir(os.path.join(out, stem)) == ["hands.json"], stem
        with open(os.path.join(out, stem, "hands.json"), "rb") as a, open(os.path.join(d, "cli", stem, "hands.json"), "rb") as b:
            assert a.read() == b.read(), stem
    assert sorted(os.listdir(out)) == sorted(os.path.splitext(os.path.basename(p))[0] for p in paths)


def test_the_ray_data_callable_gives_the_same_scenes(photos):
    d, paths = photos
    r = wildhand.ray.Reconstructor()
    some = paths[:3]
    by_path = r({"path": some})
    with open(some[0], "rb") as f:
        by_bytes = r({"bytes": [f.read(), b"not a photo"]})
    for p, scene, n in zip(by_path["path"], by_path["scene"], by_path["hands"]):
        stem = os.path.splitext(os.path.basename(p))[0]
        with open(os.path.join(d, "cli", stem, "hands.json"), encoding="utf-8") as f:
            assert scene == f.read()
        assert n == len(wildhand.Scene(scene))
    # From bytes: the same hands (the photo's name is "bytes"), and a bad row says why.
    assert wildhand.Scene(by_bytes["scene"][0])[0]["joints2d"].tolist() == wildhand.Scene(by_path["scene"][0])[0]["joints2d"].tolist()
    assert by_bytes["error"][0] == "" and "not a JPEG or PNG" in by_bytes["error"][1]
    with pytest.raises(ValueError, match="'path' or a 'bytes' column"):
        r({"image": []})
    with pytest.raises(ValueError, match="share a folder"):
        wildhand.ray.reconstruct([paths[0], paths[0]], str(d / "dup"))
