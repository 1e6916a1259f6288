"""Type stubs for wildhand (see the module's docstring)."""
import os
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str
DEFAULTS: Dict[str, Dict[str, Any]]
ArrayLike = npt.ArrayLike
Image = Union[str, os.PathLike, npt.NDArray[np.uint8]]

class HandOutput(NamedTuple):
    vertices: npt.NDArray[np.float64]
    joints: npt.NDArray[np.float64]
    mano_joints: npt.NDArray[np.float64]

class HandModel:
    use_pca: bool
    num_pca_comps: int
    flat_hand_mean: bool
    faces: npt.NDArray[np.int64]
    def __init__(self, model_path: Optional[Union[str, os.PathLike]] = None, side: str = "right", num_pca_comps: int = 10, flat_hand_mean: bool = False, use_pca: bool = True) -> None: ...
    @property
    def side(self) -> str: ...
    @property
    def num_betas(self) -> int: ...
    @property
    def num_vertices(self) -> int: ...
    def __call__(self, betas: Optional[ArrayLike] = None, hand_pose: Optional[ArrayLike] = None, global_orient: Optional[ArrayLike] = None, transl: Optional[ArrayLike] = None) -> HandOutput: ...
    def jacobian(self, betas: Optional[ArrayLike] = None, hand_pose: Optional[ArrayLike] = None, global_orient: Optional[ArrayLike] = None, points: str = "keypoints") -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...

def load_model(path: Union[str, os.PathLike], num_pca_comps: int = 10, flat_hand_mean: bool = False, use_pca: bool = True) -> HandModel: ...
def fit2d(
    keypoints: ArrayLike,
    confidence: Optional[ArrayLike] = None,
    is_left: bool = False,
    *,
    model_path: Optional[Union[str, os.PathLike]] = None,
    side: str = "right",
    init: Optional[str] = None,
    objective: str = "plausible",
    hypotheses: int = ...,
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
    fallback_rms: float = ...,
    flip_margin: float = ...,
) -> Dict[str, Any]: ...
def detect(image: Image, max_hands: int = ..., tiles: int = ..., models: Optional[Union[str, os.PathLike]] = None) -> List[Dict[str, Any]]: ...

class Scene(List[Dict[str, Any]]):
    json: str
    image: str
    width: int
    height: int
    camera: Dict[str, Any]
    focal_from: str
    solver: str
    relative: List[Dict[str, Any]]
    def __init__(self, text: str) -> None: ...

def reconstruct(image: Image, focal: Optional[float] = None, principal: Optional[Sequence[float]] = None, max_hands: int = ..., solver: str = ..., tiles: int = ..., models: Optional[Union[str, os.PathLike]] = None, inputs: str = ...) -> Scene: ...
def render(image: Image, scene: Union[Scene, str, os.PathLike], size: int = ...) -> npt.NDArray[np.uint8]: ...
