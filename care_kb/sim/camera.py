"""Rendering the scene as the user sees it (thesis 5.3, Fig. 33), with PyBullet's TinyRenderer.

The thesis' participants saw "a rendered scene of the arm from the point of view of a person
sitting on the chair mounted with the robot". Here the user sits beside the arm's pedestal,
on its −y side and a little behind it, facing +x like the arm: :func:`user_seat` puts the eye
at ``base + (−0.35, −0.60, +0.75)`` m — with the default mount (base at (0, 0, 0.60)) the eye
is at (−0.35, −0.60, 1.35), a seated adult's eye height on a raised wheelchair seat — looking
at the workspace around ``base + (0.60, 0.05, 0.20)`` = (0.6, 0.05, 0.8), the middle of the
desk top, with a 55° vertical field of view. (Closer to the pedestal, e.g. (−0.15, −0.45,
1.25), the upper arm hides half the desk.) The offsets turn with the base's yaw, so the view
follows a moved robot.

The TinyRenderer is a CPU rasteriser: it works headless (``DIRECT``), needs no display or
OpenGL, and gives the same image on every machine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from care_kb.geometry import rot_z, yaw_of
from care_kb.sim._bullet import p

Array = np.ndarray

EYE_OFFSET = (-0.35, -0.60, 0.75)
TARGET_OFFSET = (0.60, 0.05, 0.20)


@dataclass(frozen=True)
class Camera:
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov: float = 55.0
    """Vertical field of view, degrees."""
    near: float = 0.05
    far: float = 10.0
    light: tuple[float, float, float] = (-0.4, -0.6, 1.0)
    """Direction towards the light (above, behind the user's left shoulder)."""
    shadows: bool = True


def user_seat(base_pose: npt.ArrayLike) -> Camera:
    """The camera at the user's eye beside the robot mounted at ``base_pose``."""
    base = np.asarray(base_pose, dtype=float)
    R = rot_z(yaw_of(base))
    origin = base[:3, 3]
    eye = origin + R @ np.asarray(EYE_OFFSET)
    target = origin + R @ np.asarray(TARGET_OFFSET)
    return Camera(tuple(float(v) for v in eye), tuple(float(v) for v in target))  # type: ignore[arg-type]


def render(client: int, camera: Camera, width: int = 640, height: int = 480) -> Array:
    """An H×W×3 uint8 RGB image of the scene from ``camera`` (TinyRenderer)."""
    if width < 1 or height < 1 or width > 8192 or height > 8192:
        raise ValueError(f"image size {width}×{height} is outside 1..8192")
    view = p.computeViewMatrix(list(camera.eye), list(camera.target), list(camera.up),
                               physicsClientId=client)
    proj = p.computeProjectionMatrixFOV(camera.fov, width / height, camera.near, camera.far,
                                        physicsClientId=client)
    _, _, rgba, _, _ = p.getCameraImage(
        width, height, view, proj, renderer=p.ER_TINY_RENDERER, shadow=int(camera.shadows),
        lightDirection=list(camera.light), physicsClientId=client)
    img = np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))
    return np.ascontiguousarray(img[:, :, :3])

