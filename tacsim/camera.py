"""Cameras rendered by SAPIEN: RGB and depth, perspective (intrinsics) or orthographic.

Poses follow SAPIEN's camera convention: x forward, y left, z up. `look_at` builds one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tacsim.transforms import Pose


@dataclass(frozen=True)
class CameraConfig:
    """Size in pixels; either fovy_deg or explicit intrinsics (fx, fy, cx, cy in pixels)."""

    name: str
    width: int = 224
    height: int = 224
    fovy_deg: float = 45.0
    intrinsics: tuple[float, float, float, float] | None = None
    near: float = 0.01
    far: float = 5.0
    # Orthographic cameras see a (2 * half_width) x (2 * half_height) metre window instead.
    orthographic: bool = False
    ortho_half_width: float = 0.0
    ortho_half_height: float = 0.0

    def __post_init__(self) -> None:
        for k in ("width", "height"):
            v = getattr(self, k)
            if not isinstance(v, int) or v <= 0:
                raise ValueError(f"camera {self.name}: {k} must be a positive integer, got {v!r}")
        if not 0 <= self.near < self.far:
            raise ValueError(f"camera {self.name}: need 0 <= near < far, got {self.near}, {self.far}")
        if self.orthographic and (self.ortho_half_width <= 0 or self.ortho_half_height <= 0):
            raise ValueError(f"camera {self.name}: orthographic cameras need positive half extents")
        if not self.orthographic and self.intrinsics is None and not 0 < self.fovy_deg < 180:
            raise ValueError(f"camera {self.name}: fovy_deg must be in (0, 180), got {self.fovy_deg}")


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> Pose:
    """Camera pose at `eye` looking at `target` (SAPIEN convention: x forward, y left, z up)."""
    eye, target, up = (np.asarray(v, np.float64) for v in (eye, target, up))
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    left = np.cross(up, fwd)
    if np.linalg.norm(left) < 1e-9:
        left = np.cross([0.0, 1.0, 0.0], fwd)
    left /= np.linalg.norm(left)
    upv = np.cross(fwd, left)
    from scipy.spatial.transform import Rotation
    return Pose.from_rotation(eye, Rotation.from_matrix(np.stack([fwd, left, upv], axis=1)))


class Camera:
    """A SAPIEN camera, fixed in the world or mounted on a body link (moved on every sync)."""

    def __init__(self, scene, config: CameraConfig):
        import sapien
        self.config = config
        self.entity = sapien.Entity()
        self.entity.name = f"camera/{config.name}"
        self.component = sapien.render.RenderCameraComponent(config.width, config.height)
        self.entity.add_component(self.component)
        scene.add_entity(self.entity)
        # Projection parameters must be set after the entity joins the scene: SAPIEN 3.0.3 silently
        # rescales an orthographic window that was set before (seen as a 2x magnification).
        c = config
        if c.orthographic:
            self.component.set_orthographic_parameters(c.near, c.far, -c.ortho_half_width, c.ortho_half_width,
                                                       -c.ortho_half_height, c.ortho_half_height)
        elif c.intrinsics is not None:
            fx, fy, cx, cy = c.intrinsics
            self.component.set_perspective_parameters(c.near, c.far, fx, fy, cx, cy, 0.0)
        else:
            self.component.set_fovy(np.deg2rad(c.fovy_deg), compute_x=True)
            self.component.near, self.component.far = c.near, c.far
        self.mount = None  # (world, body, link, local Pose) when mounted
        self._unread = False  # a picture was taken and not read back yet (see finish_picture)

    def set_pose(self, pose: Pose) -> None:
        import sapien
        self.entity.set_pose(sapien.Pose(pose.p, pose.q))

    @property
    def intrinsic_matrix(self) -> np.ndarray:
        return np.asarray(self.component.get_intrinsic_matrix())

    def take_picture(self) -> None:
        self._unread = True  # before the call: a Ctrl-C lands when it returns, before the next line
        self.component.take_picture()

    def _read(self, texture: str) -> np.ndarray:
        out = self.component.get_picture(texture)
        self._unread = False
        return out

    def finish_picture(self) -> None:
        """Read back a picture that was taken and not read yet (a no-op otherwise).

        SAPIEN 3.0 segfaults when an entity leaves the scene while a camera's picture is unread, which
        is what a Ctrl-C between `take_picture` and its read did (the first picture of a process takes
        ~10-25 s of lavapipe shader work, so a Ctrl-C in a command's first seconds landed there).
        `World.close` calls this before it empties the scene."""
        if self._unread:
            self._read("Position")

    def position(self) -> np.ndarray:
        """Camera-space positions (H, W, 4) of the last picture: OpenGL axes, z < 0 in front; w = 1
        where nothing was hit."""
        return self._read("Position")

    def rgb(self) -> np.ndarray:
        col = self._read("Color")
        return (np.clip(col[..., :3], 0, 1) * 255 + 0.5).astype(np.uint8)

    def depth(self) -> np.ndarray:
        """Distance along the viewing axis (m), 0 where nothing was hit."""
        pos = self.position()
        d = -pos[..., 2]
        d[pos[..., 3] >= 1] = 0.0
        return d.astype(np.float32)
