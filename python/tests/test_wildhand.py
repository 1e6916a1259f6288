"""The Python package against facts from outside it: smplx's vertices (the committed
fixture), the command line's own outputs for the same inputs (to 1e-9), finite
differences, and bad input that must raise ValueError or OSError, never crash or run code.

The command line is found at $WILDHAND_BIN, else target/release/wildhand, else
target/debug/wildhand (`cargo build -p wildhand`); the reference photos at
../shared/reference; the detector's models where the library looks ($WILDHAND_MODELS, else
the cache under $XDG_CACHE_HOME or ~/.cache). A missing one skips its tests through `need`,
which follows the Rust tests' helper (wildhand_model::testing): it fails instead under the
dependency's WILDHAND_REQUIRE_* or WILDHAND_REQUIRE_ALL (as .ci/run sets it under CI=true),
and appends its "skipped:" line to $WILDHAND_SKIP_LOG for .ci/run to count.
"""
import faulthandler
import json
import os
import pickle
import subprocess
import stat
import threading

import numpy as np
import pytest

import wildhand

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FIXTURE = os.path.join(ROOT, "crates", "model", "tests", "fixtures", "smplx_reference.npz")
REFERENCE = os.path.join(os.path.dirname(ROOT), "shared", "reference", "wild")
# As crates/detect/src/models.rs default_dir and wildhand_model::cache_root find them.
MODELS = os.environ.get("WILDHAND_MODELS") or os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "wildhand", "mediapipe-0.10.14")


def _set(var):
    return os.environ.get(var, "") not in ("", "0")


def need(what, ok, var="WILDHAND_REQUIRE_REFERENCE"):
    """Goes on when `ok`; else fails under `var` or WILDHAND_REQUIRE_ALL, or skips."""
    if ok:
        return
    if _set(var) or _set("WILDHAND_REQUIRE_ALL"):
        pytest.fail(f"{what} is required ({var} or WILDHAND_REQUIRE_ALL is set)")
    line = f"skipped: python/tests: no {what}"
    if os.environ.get("WILDHAND_SKIP_LOG"):
        with open(os.environ["WILDHAND_SKIP_LOG"], "a") as f:
            f.write(line + "\n")
    pytest.skip(line)


def cli():
    for p in (os.environ.get("WILDHAND_BIN"), os.path.join(ROOT, "target", "release", "wildhand"), os.path.join(ROOT, "target", "debug", "wildhand")):
        if p and os.path.exists(p):
            return p
    need("wildhand binary (cargo build -p wildhand)", False, "WILDHAND_REQUIRE_BINARY")


def reference(name):
    p = os.path.join(REFERENCE, name)
    need(p, os.path.exists(p))
    return p


def close(a, b, tol, at=""):
    """Two records (dicts, lists, arrays, numbers) equal to `tol`, key by key."""
    if isinstance(b, dict):
        assert isinstance(a, dict) and set(a) == set(b), f"{at}: keys {sorted(a)} != {sorted(b)}"
        for k in b:
            close(a[k], b[k], tol, f"{at}.{k}")
    elif isinstance(b, (list, np.ndarray)) and not (isinstance(b, np.ndarray) and b.dtype.kind in "fiu"):
        assert len(a) == len(b), at
        for i, (x, y) in enumerate(zip(a, b)):
            close(x, y, tol, f"{at}[{i}]")
    elif isinstance(b, (float, int, np.ndarray)) and not isinstance(b, bool):
        x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        assert x.shape == y.shape, f"{at}: {x.shape} != {y.shape}"
        assert np.all(np.abs(x - y) <= tol), f"{at}: largest difference {np.max(np.abs(x - y))}"
    else:
        assert a == b, f"{at}: {a!r} != {b!r}"


def test_forward_matches_smplx_to_a_micrometre():
    f = np.load(FIXTURE)
    k = 0
    while f"case{k}_config" in f:
        use_pca, ncomps, flat = f[f"case{k}_config"][:3]
        m = wildhand.HandModel(num_pca_comps=int(ncomps) if use_pca == 1 else 10, use_pca=use_pca == 1, flat_hand_mean=flat == 1)
        betas, pose, orient = f[f"case{k}_betas"], f[f"case{k}_pose"], f[f"case{k}_orient"]
        b = orient.size // 3
        out = m(betas=betas.reshape(b, -1), hand_pose=pose.reshape(b, -1), global_orient=orient.reshape(b, 3))
        np.testing.assert_allclose(out.vertices.reshape(-1), f[f"case{k}_vertices"].reshape(-1), atol=1e-6, rtol=0)
        np.testing.assert_allclose(out.mano_joints.reshape(-1), f[f"case{k}_joints"].reshape(-1), atol=1e-6, rtol=0)
        k += 1
    assert k > 0


def test_forward_batches_translates_and_gives_the_rest_pose():
    m = wildhand.HandModel(flat_hand_mean=True)
    rest = m()
    # The flat hand at rest is the template, whatever the batch.
    many = m(betas=np.zeros((5, 10)))
    assert many.vertices.shape == (5, m.num_vertices, 3) and many.joints.shape == (5, 21, 3)
    np.testing.assert_array_equal(many.vertices[3], rest.vertices[0])
    t = np.array([[0.1, -0.2, 0.3]])
    np.testing.assert_allclose(m(transl=t).vertices[0], rest.vertices[0] + t[0], atol=1e-15)
    # A pure global rotation rotates every vertex about the root joint.
    r = np.array([0.0, 0.0, np.pi / 2])
    turned = m(global_orient=r)
    root = rest.mano_joints[0, 0]
    rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(turned.vertices[0], (rest.vertices[0] - root) @ rz.T + root, atol=1e-12)
    assert m.faces.shape[1] == 3 and m.faces.dtype == np.int64 and m.faces.max() == m.num_vertices - 1


def test_jacobian_matches_finite_differences():
    m = wildhand.HandModel()
    rng = np.random.default_rng(3)
    x = [rng.normal(size=10) * 0.02, rng.normal(size=10), rng.normal(size=3) * 0.5]
    values, jac = m.jacobian(*x)
    assert values.shape == (21, 3) and jac.shape == (63, 23)
    np.testing.assert_allclose(values, m(*x).joints[0], atol=1e-12)
    h = 1e-6
    flat = np.concatenate(x)
    for c in range(23):
        up, down = flat.copy(), flat.copy()
        up[c] += h
        down[c] -= h
        split = lambda v: (v[:10], v[10:20], v[20:])
        fd = (m(*split(up)).joints[0] - m(*split(down)).joints[0]).reshape(-1) / (2 * h)
        np.testing.assert_allclose(jac[:, c], fd, atol=1e-6, err_msg=f"column {c}")


def test_bad_model_input_raises_value_error():
    m = wildhand.HandModel()
    with pytest.raises(ValueError, match=r"betas must have shape \(2, 10\)"):
        m(betas=np.zeros((2, 9)), hand_pose=np.zeros((2, 10)))
    with pytest.raises(ValueError, match="hand_pose must have shape"):
        m(hand_pose=np.zeros((1, 45)))
    with pytest.raises(ValueError, match="real numbers"):
        m(betas=np.array(["a"] * 10))
    with pytest.raises(ValueError, match="not finite"):
        m(betas=np.full(10, np.nan))
    with pytest.raises(ValueError, match="num_pca_comps"):
        wildhand.HandModel(num_pca_comps=46)
    with pytest.raises(ValueError, match="side"):
        wildhand.HandModel(side="middle")
    with pytest.raises(ValueError, match="one hand"):
        m.jacobian(betas=np.zeros((2, 10)))


class Boom:
    """Unpickling this runs os.system: a malicious model file."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_model_files_are_read_never_executed(tmp_path):
    marker = tmp_path / "ran"
    evil = tmp_path / "MANO_RIGHT.pkl"
    evil.write_bytes(pickle.dumps({"v_template": Boom(str(marker))}, protocol=2))
    with pytest.raises(ValueError) as e:
        wildhand.load_model(evil)
    assert str(evil) in str(e.value)
    assert not marker.exists(), "the pickle's code ran"
    with pytest.raises(OSError):
        wildhand.load_model(tmp_path / "missing.pkl")
    (tmp_path / "short.pkl").write_bytes(b"\x80\x02}q\x00(X")
    with pytest.raises(ValueError, match="short.pkl"):
        wildhand.load_model(tmp_path / "short.pkl")


def crop_keypoints(name):
    a = json.load(open(reference(name)))
    pts = np.array(a["hand_pts"], dtype=float)
    return pts[:, :2], bool(a.get("is_left", 0))


@pytest.mark.parametrize("crop", ["crop_0.json", "crop_1.json"])
@pytest.mark.parametrize("objective", ["plausible", "paper"])
def test_fit2d_is_the_command_lines_fit(tmp_path, crop, objective):
    pts, is_left = crop_keypoints(crop)
    out = tmp_path / "fit.json"
    subprocess.run([cli(), "fit2d", "--keypoints", reference(crop), "--out", str(out), "--objective", objective, "--quiet"], check=True, stderr=subprocess.DEVNULL)
    want = wildhand._arrays(json.load(open(out)))
    got = wildhand.fit2d(pts, is_left=is_left, objective=objective)
    got.pop("seconds"), want.pop("seconds")
    close(got, want, 1e-9)
    # The record's contract: joints2d = s (R J)_xy + t.
    np.testing.assert_allclose(got["joints2d"], got["s"] * got["joints3d"][:, :2] + got["t"], atol=1e-6)


def test_fit2d_bad_input_names_it():
    pts, _ = crop_keypoints("crop_0.json")
    with pytest.raises(ValueError, match=r"keypoints must have shape \(21, 2\)"):
        wildhand.fit2d(pts[:20])
    bad = pts.copy()
    bad[3, 0] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        wildhand.fit2d(bad)
    bad[3, 0] = 1e300
    with pytest.raises(ValueError, match="at most 1e6"):
        wildhand.fit2d(bad)
    with pytest.raises(ValueError, match="hypotheses must be from 1 to 4096"):
        wildhand.fit2d(pts, hypotheses=0)
    with pytest.raises(ValueError, match="pose_weight"):
        wildhand.fit2d(pts, pose_weight=float("inf"))
    with pytest.raises(ValueError, match="objective must be paper or plausible"):
        wildhand.fit2d(pts, objective="best")
    with pytest.raises(ValueError, match="confidence"):
        wildhand.fit2d(pts, confidence=np.full(21, 2.0))


def test_reconstruct_and_render_are_the_command_lines(tmp_path):
    photo = reference("image_1.jpg")
    need(f"detector models in {MODELS}", os.path.exists(os.path.join(MODELS, "palm_detection_full.tflite")), "WILDHAND_REQUIRE_MODELS")
    out = tmp_path / "r"
    subprocess.run([cli(), "reconstruct", photo, "--out", str(out), "--quiet"], check=True, stderr=subprocess.DEVNULL)
    want = json.load(open(out / "hands.json"))
    scene = wildhand.reconstruct(photo)
    assert len(scene) == 2 and (scene.width, scene.height) == (1920, 1080)
    close(json.loads(scene.json), want, 1e-9)
    assert scene[0]["vertices"].shape[1] == 3 and isinstance(scene[0]["is_left"], bool)
    # Against the truth, not only the command line: image_1's annotated right hand is one
    # of the two, as close as crates/cli/tests/reconstruct.rs holds the command line's
    # (image_1_gives_both_hands_and_the_annotated_one_is_picked: under 12 px, the
    # detector's mean error of about 5 px on this photo plus the fit's own; 10.1 px measured).
    ann = json.load(open(reference("image_1.json")))
    truth = np.asarray(ann["hand_pts"], dtype=float)[:, :2]
    errs = [float(np.linalg.norm(h["joints2d"] - truth, axis=1).mean()) for h in scene]
    k = int(np.argmin(errs))
    assert ann["is_left"] == 0 and not scene[k]["is_left"] and errs[k] < 12.0, errs
    # The same photo as an array (decoded by Pillow, whose JPEG decoder rounds a little
    # differently): the same hands, within a pixel or two.
    from_array = wildhand.reconstruct(np.asarray(read_jpeg(photo)))
    assert [h["is_left"] for h in from_array] == [h["is_left"] for h in want["hands"]]
    for h, w in zip(from_array, want["hands"]):
        assert np.abs(h["joints2d"] - np.asarray(w["joints2d"])).mean() < 2.0
    # The overlay is overlay.png's pixels.
    overlay = wildhand.render(photo, scene)
    png = read_png(out / "overlay.png")
    assert overlay.shape == png.shape and overlay.dtype == np.uint8
    assert np.array_equal(overlay, png)
    np.testing.assert_array_equal(wildhand.render(photo, out / "hands.json"), overlay)
    # The detector's records are `wildhand detect`'s, to the last bit.
    hands = wildhand.detect(photo)
    assert len(hands) == 2 and hands[0]["hand_pts"].shape == (21, 3)
    subprocess.run([cli(), "detect", "--image", photo, "--out", str(out / "det.json")], check=True)
    with open(out / "det.json", encoding="utf-8") as f:
        file_hands = json.load(f)["hands"]
    for h, w in zip(hands, file_hands):
        assert h["is_left"] == w["is_left"] and np.array_equal(h["hand_pts"], np.asarray(w["hand_pts"])) and h["region"] == w["region"]
    # The default reads with the depth network; the keypoints alone, as `reconstruct
    # --inputs 2d` reads the photo; and the default calls after it are as before.
    assert all(h["inputs"] == "depth" for h in want["hands"])
    subprocess.run([cli(), "reconstruct", photo, "--out", str(out / "d"), "--inputs", "2d", "--quiet"], check=True, stderr=subprocess.DEVNULL)
    flat = wildhand.reconstruct(photo, inputs="2d")
    close(json.loads(flat.json), json.load(open(out / "d" / "hands.json")), 1e-9)
    assert all(h["inputs"] == "2d" for h in json.loads(flat.json)["hands"])
    close(json.loads(wildhand.reconstruct(photo).json), want, 1e-9)


def pil():
    """Pillow (.ci/run installs it), or the skip."""
    try:
        import PIL.Image
    except ImportError:
        need("Pillow (pip install pillow)", False, "WILDHAND_REQUIRE_PILLOW")
    return PIL.Image


def read_png(path):
    return np.asarray(pil().open(path).convert("RGB"))


def read_jpeg(path):
    return pil().open(path).convert("RGB")


def test_bad_images_raise():
    with pytest.raises(ValueError, match="uint8"):
        wildhand.detect(np.zeros((10, 10, 3), dtype=np.float32))
    with pytest.raises(ValueError, match="uint8"):
        wildhand.reconstruct(np.zeros((10, 10), dtype=np.uint8))
    with pytest.raises((OSError, ValueError), match="nope.jpg"):
        wildhand.reconstruct("/nope.jpg")
    with pytest.raises(ValueError, match="focal must be a positive number"):
        wildhand.reconstruct(np.zeros((8, 8, 3), dtype=np.uint8), focal=-1)
    with pytest.raises(ValueError, match="inputs must be"):
        wildhand.reconstruct(np.zeros((8, 8, 3), dtype=np.uint8), inputs="3d")


def test_a_photo_with_no_hand_is_an_answer(tmp_path):
    """Issue #45: a photo where the detector finds no hand gives an empty Scene and an empty
    list, not an error; the overlay of that Scene is the photo's, nothing drawn."""
    need(f"detector models in {MODELS}", os.path.exists(os.path.join(MODELS, "palm_detection_full.tflite")), "WILDHAND_REQUIRE_MODELS")
    grey = np.full((240, 320, 3), 128, dtype=np.uint8)
    scene = wildhand.reconstruct(grey)
    assert len(scene) == 0 and scene.relative == [] and (scene.width, scene.height) == (320, 240)
    assert json.loads(scene.json)["hands"] == []
    assert wildhand.detect(grey) == []
    overlay = wildhand.render(grey, scene)
    assert overlay.dtype == np.uint8 and overlay.shape[2] == 3 and (overlay == 128).all()


def test_calls_release_the_gil_while_they_work(tmp_path):
    """A call holds the GIL only to read its arguments: while it works, Python runs. Shown
    with a handshake, not a rate: the model is read from a FIFO, so the call blocks inside
    Rust until this thread, which needs the GIL to go on, writes it. Released, the call
    gets the bytes and refuses them; held, both wait for ever, and the watchdog (a C
    thread of faulthandler's, needing no GIL) ends the run as a failure. (The rate at which
    Python runs beside a long fit2d is measured by python/benches/gil.py.)"""
    fifo = tmp_path / "hand.npz"
    os.mkfifo(fifo)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    got = {}

    def work():
        try:
            wildhand.load_model(fifo)
        except (ValueError, OSError) as e:
            got["error"] = str(e)

    # Not a timing: a limit that only a deadlock reaches.
    faulthandler.dump_traceback_later(300, exit=True)
    try:
        t = threading.Thread(target=work)
        t.start()
        # Opens once the call opens it for reading, inside Rust; returning from it, and
        # writing, needs the GIL.
        fd = os.open(fifo, os.O_WRONLY)
        os.write(fd, b"not a model")
        os.close(fd)
        t.join()
    finally:
        faulthandler.cancel_dump_traceback_later()
    assert "not a model file" in got.get("error", ""), got


def test_defaults_are_the_command_lines():
    """The package takes its defaults from the library (one owner), so they are the ones
    the command line's --help prints, and the signatures show them."""
    import inspect
    import re
    import subprocess
    exe = cli()
    helps = {c: subprocess.run([exe, *c.split(), "--help"], capture_output=True, text=True, check=True).stdout for c in ("reconstruct", "fit2d")}

    def shown(cmd, flag):
        m = re.search(r"--" + flag + r" <[A-Z_]+>\n(?:.*\n)*?\s+\[default: ([^\]]+)\]", helps[cmd])
        assert m, f"{cmd} --{flag}: no default in its help"
        return m.group(1)

    photo, fit = wildhand.DEFAULTS["photo"], wildhand.DEFAULTS["fit"]
    assert str(photo["max_hands"]) == shown("reconstruct", "max-hands")
    assert str(photo["size"]) == shown("reconstruct", "size")
    assert str(photo["tiles"]) == shown("reconstruct", "tiles")
    assert photo["solver"] == shown("reconstruct", "solver")
    assert str(fit["hypotheses"]) == shown("fit2d", "hypotheses")
    assert float(fit["fallback_rms"]) == float(shown("fit2d", "fallback-rms"))
    assert float(fit["flip_margin"]) == float(shown("fit2d", "flip-margin"))
    sig = inspect.signature(wildhand.reconstruct).parameters
    assert (sig["max_hands"].default, sig["solver"].default, sig["tiles"].default) == (photo["max_hands"], photo["solver"], photo["tiles"])
    assert inspect.signature(wildhand.fit2d).parameters["hypotheses"].default == fit["hypotheses"]
    assert inspect.signature(wildhand.render).parameters["size"].default == photo["size"]
