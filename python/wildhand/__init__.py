"""wildhand: 3D hand shape and pose from one RGB image, from Python.

The hand model posed as smplx's MANO class poses it (with no MANO licence: a licence-free
built-in hand is the default; the official MANO_RIGHT.pkl / MANO_LEFT.pkl load safely), the
2D fit, the hand detector and the whole photo pipeline, in Rust, with numpy arrays in and
out and no torch. Every result is the command line's to the last bit; errors raise
ValueError (bad input) or OSError (a file the system cannot read), with its messages.

    import wildhand
    hand = wildhand.HandModel()
    out = hand(betas=np.zeros((1, 10)), hand_pose=np.zeros((1, 10)))
    out.vertices.shape, out.joints.shape          # (1, 778, 3), (1, 21, 3)
    scene = wildhand.reconstruct("photo.jpg")      # every hand, as hands.json has it
    overlay = wildhand.render("photo.jpg", scene)  # (H, W, 3) uint8
"""
import json
import os
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Union

import numpy as np

from . import _wildhand

__version__ = _wildhand.__version__
#: The pipeline's own defaults (`photo`: reconstruct's options; `fit`: fit2d's), read from
#: the Rust library that the command line uses too; the signatures below take theirs here.
DEFAULTS: Dict[str, Dict[str, Any]] = json.loads(_wildhand.defaults())
_PHOTO, _FIT = DEFAULTS["photo"], DEFAULTS["fit"]
__all__ = ["DEFAULTS", "HandModel", "HandOutput", "Scene", "load_model", "fit2d", "detect", "reconstruct", "render"]


def _f64(name: str, x: Any, ndim: Optional[int] = None) -> np.ndarray:
    """`x` as a C-contiguous float64 array, or a ValueError naming `name`."""
    a = np.asarray(x)
    if a.dtype == object or not (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating) or a.dtype == bool):
        raise ValueError(f"{name} must be an array of real numbers, not of dtype {a.dtype}")
    a = np.ascontiguousarray(a, dtype=np.float64)
    if ndim is not None and a.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimensions, not shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} holds a value that is not finite")
    return a


def _arrays(v: Any) -> Any:
    """A record read from JSON, with every list of numbers as a numpy array."""
    if isinstance(v, dict):
        return {k: _arrays(x) for k, x in v.items()}
    if isinstance(v, list):
        if v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            return np.asarray(v, dtype=np.float64)
        items = [_arrays(x) for x in v]
        if items and all(isinstance(x, np.ndarray) for x in items) and len({x.shape for x in items}) == 1:
            return np.stack(items)
        return items
    return v


def _path(p: Any) -> Optional[str]:
    return None if p is None else os.fspath(p)


class HandOutput(NamedTuple):
    """What a HandModel call returns: `vertices` (B, V, 3) and `joints` (B, 21, 3, OpenPose
    order: the 16 joints and the five fingertips), metres, plus `transl`; `mano_joints`
    (B, 16, 3) are the 16 joints in MANO order (smplx's `joints`)."""

    vertices: np.ndarray
    joints: np.ndarray
    mano_joints: np.ndarray


class HandModel:
    """The hand model M(beta, theta), called as smplx's MANO is.

    `model_path`: an official MANO_RIGHT.pkl / MANO_LEFT.pkl, or an .npz with MANO's keys
    (read without executing anything from it); None is the built-in hand of `side`.
    `num_pca_comps` pose coefficients (use_pca=True) or 45 axis-angle values; with
    `flat_hand_mean=False` (MANO's default) the zero pose is the mean hand.
    """

    def __init__(self, model_path: Any = None, side: str = "right", num_pca_comps: int = 10, flat_hand_mean: bool = False, use_pca: bool = True):
        if side not in ("right", "left"):
            raise ValueError(f'side must be "right" or "left", not {side!r}')
        self._m = _wildhand.Model(_path(model_path), side, int(num_pca_comps), bool(flat_hand_mean), bool(use_pca))
        self.use_pca = bool(use_pca)
        self.num_pca_comps = int(num_pca_comps) if use_pca else 45
        self.flat_hand_mean = bool(flat_hand_mean)
        self.faces = self._m.faces()

    @property
    def side(self) -> str:
        return self._m.side

    @property
    def num_betas(self) -> int:
        return self._m.num_betas

    @property
    def num_vertices(self) -> int:
        return self._m.num_vertices

    def _batch(self, betas: Any, hand_pose: Any, global_orient: Any, transl: Any):
        given = [x for x in (betas, hand_pose, global_orient, transl) if x is not None]
        b = 1
        for x in given:
            a = np.asarray(x)
            if a.ndim >= 1:
                b = a.shape[0] if a.ndim == 2 else 1
                break
        def arr(name, x, cols):
            if x is None:
                return np.zeros((b, cols))
            a = _f64(name, x)
            if a.ndim == 1:
                a = a[None, :]
            if a.shape != (b, cols):
                raise ValueError(f"{name} must have shape ({b}, {cols}), not {np.shape(x)}")
            return a
        return (arr("betas", betas, self.num_betas), arr("hand_pose", hand_pose, self._m.num_pose), arr("global_orient", global_orient, 3), arr("transl", transl, 3))

    def __call__(self, betas: Any = None, hand_pose: Any = None, global_orient: Any = None, transl: Any = None) -> HandOutput:
        """Poses a batch: betas (B, 10), hand_pose (B, num_pca_comps or 45), global_orient
        (B, 3) axis-angle and transl (B, 3), each optional (zeros) and a 1-D array taken as
        B = 1."""
        v, k, j = self._m.forward(*self._batch(betas, hand_pose, global_orient, transl))
        return HandOutput(v, k, j)

    def jacobian(self, betas: Any = None, hand_pose: Any = None, global_orient: Any = None, points: str = "keypoints"):
        """One hand's points ("keypoints": the 21, "vertices" or "joints": MANO's 16) and
        their Jacobian: (values (N, 3), J (3 N, P)) with P = betas, then hand_pose, then
        global_orient (transl adds the identity)."""
        b, p, o, _ = self._batch(betas, hand_pose, global_orient, None)
        if b.shape[0] != 1:
            raise ValueError(f"jacobian is for one hand, not a batch of {b.shape[0]}")
        return self._m.jacobian(b[0], p[0], o[0], points)


def load_model(path: Any, num_pca_comps: int = 10, flat_hand_mean: bool = False, use_pca: bool = True) -> HandModel:
    """A model file (MANO_RIGHT.pkl / MANO_LEFT.pkl, or an .npz with MANO's keys) as a
    HandModel, read as the command line reads it: pickles are parsed, never executed."""
    return HandModel(model_path=path, num_pca_comps=num_pca_comps, flat_hand_mean=flat_hand_mean, use_pca=use_pca)


def fit2d(
    keypoints: Any,
    confidence: Any = None,
    is_left: bool = False,
    *,
    model_path: Any = None,
    side: str = "right",
    init: Optional[str] = None,
    objective: str = "plausible",
    hypotheses: int = _FIT["hypotheses"],
    pose_space: str = "pca",
    ncomps: Optional[int] = None,
    shape_weight: Optional[float] = None,
    pose_weight: Optional[float] = None,
    robust: Optional[float] = None,
    limit_weight: Optional[float] = None,
    penetration_weight: Optional[float] = None,
    proportion_weight: Optional[float] = None,
    pose_bound: Optional[float] = None,
    pose_bound_weight: Optional[float] = None,
    fallback_rms: float = _FIT["fallback_rms"],
    flip_margin: float = _FIT["flip_margin"],
) -> Dict[str, Any]:
    """Fits the hand model and a weak-perspective camera to one hand's 21 keypoints (pixels,
    OpenPose order), as `wildhand fit2d` does with the same settings (its flags, as keyword
    arguments). Returns the record `fit2d` writes, as a dict with arrays: betas, pose, rot,
    t, s, joints2d, joints3d, vertices, objective, iterations, plausibility, ..."""
    k = _f64("keypoints", keypoints, 2)
    c = np.ones(21) if confidence is None else _f64("confidence", confidence, 1)
    weights = [None if w is None else float(w) for w in (shape_weight, pose_weight, robust, limit_weight, penetration_weight, proportion_weight, pose_bound, pose_bound_weight)]
    for name, w in zip(("shape_weight", "pose_weight", "robust", "limit_weight", "penetration_weight", "proportion_weight", "pose_bound", "pose_bound_weight"), weights):
        if w is not None and not np.isfinite(w):
            raise ValueError(f"{name} must be a number from 0.0 to 1000000000000.0, not {w!r}")
    text = _wildhand.fit2d(k, c, bool(is_left), _path(model_path), side, init, objective, int(hypotheses), pose_space, None if ncomps is None else int(ncomps), weights, float(fallback_rms), float(flip_margin))
    return _arrays(json.loads(text))


def _image(image: Any) -> Any:
    if isinstance(image, (str, os.PathLike)):
        return os.fspath(image)
    if isinstance(image, (bytes, bytearray, memoryview)):
        return bytes(image)
    a = np.asarray(image)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"image must be a path or an (H, W, 3) uint8 array, not {a.dtype} of shape {a.shape}")
    return np.ascontiguousarray(a)


def detect(image: Any, max_hands: int = _PHOTO["max_hands"], tiles: int = _PHOTO["tiles"], models: Any = None) -> List[Dict[str, Any]]:
    """Every hand the detector (MediaPipe's palm and landmark models, run in Rust) finds in
    a photo (a path, a file's bytes or an (H, W, 3) uint8 array), most confident palm
    first, each the record `wildhand detect` writes in its file's `hands`: `hand_pts` (21, 3)
    (u, v in pixels and the confidence), `is_left` (1 or 0), `depth`, `world` (the world
    landmarks, metres), `presence`, `palm_score`, `handedness` and `region`. A photo with no
    hand gives an empty list; one that cannot be read raises."""
    return _arrays(json.loads(_wildhand.detect(_image(image), int(max_hands), int(tiles), _path(models))))


class Scene(list):
    """A photo's hands, as `wildhand reconstruct` writes hands.json: a list of hand records
    (dicts with arrays), with the photo's `width`, `height`, `camera` and the hands'
    `relative` placement as attributes, and `json`, the file's text."""

    def __init__(self, text: str):
        d = json.loads(text)
        super().__init__(_arrays(d["hands"]))
        self.json = text
        self.image = d["image"]
        self.width, self.height = d["width"], d["height"]
        self.camera = _arrays(d["camera"])
        self.focal_from = d["focal_from"]
        self.solver = d["solver"]
        self.relative = _arrays(d["relative"])


def reconstruct(image: Any, focal: Optional[float] = None, principal: Optional[Sequence[float]] = None, max_hands: int = _PHOTO["max_hands"], solver: str = _PHOTO["solver"], tiles: int = _PHOTO["tiles"], models: Any = None, inputs: str = _PHOTO["inputs"]) -> Scene:
    """Every hand in a photo (a path or a JPEG/PNG file's bytes, turned upright by its
    EXIF, or an (H, W, 3) uint8 array), each solved from its keypoints (net-fit, net or
    fit; the network reading the keypoints alone, "2d", or with the landmark model's
    relative depth, "depth") and placed in the camera's frame, as `wildhand reconstruct` does: the Scene of
    hands.json (its `json` is the file's text, byte for byte). A photo with no hand is an
    answer, not an error: a Scene with no hands (len 0); one that cannot be read raises."""
    p = None if principal is None else [float(x) for x in _f64("principal", principal, 1)]
    if p is not None and len(p) != 2:
        raise ValueError("principal must be two numbers, cx and cy")
    f = None if focal is None else float(focal)
    return Scene(_wildhand.reconstruct(_image(image), f, p, int(max_hands), solver, int(tiles), _path(models), inputs))


def render(image: Any, scene: Union[Scene, str, os.PathLike], size: int = _PHOTO["size"]) -> np.ndarray:
    """The overlay `wildhand reconstruct` writes (overlay.png: the meshes over the photo,
    cropped around the hands, `size` px on the longer side), as an (H, W, 3) uint8 array, for
    a Scene or a hands.json file."""
    if isinstance(scene, Scene):
        text = scene.json
    else:
        with open(os.fspath(scene), "r", encoding="utf-8") as fh:
            text = fh.read()
    return _wildhand.render(_image(image), text, int(size))
