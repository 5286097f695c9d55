"""Pinhole cameras in Drake's convention, as plain numpy (no pydrake).

Conventions (the same as Drake's `CameraInfo` / `RgbdSensor`):

- camera frame C: +z along the optical axis (forward), +x to the right in the image,
  +y down in the image;
- pixel coordinates (u, v) = (column, row), with the *centre* of pixel (i, j) at
  (u, v) = (j, i); so Drake's default principal point is cx = width/2 - 0.5;
- a point p_C = (x, y, z) with z > 0 projects to u = fx x / z + cx, v = fy y / z + cy;
- the camera pose X_WC is a 4x4 homogeneous matrix (world from camera), i.e.
  `RigidTransform.GetAsMatrix4()`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from baltazar_drake.errors import BaltazarError


@dataclass(frozen=True)
class CameraIntrinsics:
    """Focal lengths and principal point in pixels, and the image size."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self):
        if not (self.fx > 0 and self.fy > 0):
            raise BaltazarError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")
        if not (self.width > 0 and self.height > 0):
            raise BaltazarError(f"image size must be positive, got {self.width}x{self.height}")

    @staticmethod
    def from_fov_y(width: int, height: int, fov_y: float) -> "CameraIntrinsics":
        """Square pixels and a centred principal point, as Drake's CameraInfo(w, h, fov_y)."""
        f = 0.5 * height / np.tan(0.5 * fov_y)
        return CameraIntrinsics(f, f, 0.5 * width - 0.5, 0.5 * height - 0.5, int(width), int(height))

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


def as_pose_matrix(X) -> np.ndarray:
    """A 4x4 float matrix from a 4x4 array, a 16-vector (row-major) or anything with
    `GetAsMatrix4()` (a Drake RigidTransform); checks that the rotation is proper."""
    if hasattr(X, "GetAsMatrix4"):
        X = X.GetAsMatrix4()
    X = np.asarray(X, dtype=float)
    if X.shape == (16,):
        X = X.reshape(4, 4)
    if X.shape != (4, 4):
        raise BaltazarError(f"a pose must be a 4x4 matrix or a 16-vector, got shape {X.shape}")
    R = X[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise BaltazarError("the pose's rotation block is not a proper rotation matrix")
    return X


@dataclass(frozen=True, eq=False)
class PinholeCamera:
    """One camera: intrinsics and its world pose X_WC (4x4)."""

    intrinsics: CameraIntrinsics
    X_WC: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "X_WC", as_pose_matrix(self.X_WC))

    @property
    def R_WC(self) -> np.ndarray:
        return self.X_WC[:3, :3]

    @property
    def p_WC(self) -> np.ndarray:
        return self.X_WC[:3, 3]

    def project(self, p_W) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) and depths z_C (N,) of world points (N, 3) or (3,).

        Points at or behind the camera plane (z_C <= 0) get NaN pixel coordinates.
        """
        p_W = np.atleast_2d(np.asarray(p_W, dtype=float))
        p_C = (p_W - self.p_WC) @ self.R_WC          # R_CW p = R_WC^T p, row-wise
        z = p_C[:, 2]
        k = self.intrinsics
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.column_stack([k.fx * p_C[:, 0] / z + k.cx, k.fy * p_C[:, 1] / z + k.cy])
        uv[z <= 0] = np.nan
        return uv, z

    def rays(self, uv) -> tuple[np.ndarray, np.ndarray]:
        """The ray through each pixel (N, 2): origin p_WC (3,) and unit directions (N, 3) in W."""
        uv = np.atleast_2d(np.asarray(uv, dtype=float))
        k = self.intrinsics
        d_C = np.column_stack([(uv[:, 0] - k.cx) / k.fx, (uv[:, 1] - k.cy) / k.fy,
                               np.ones(len(uv))])
        d_W = d_C @ self.R_WC.T
        d_W /= np.linalg.norm(d_W, axis=1, keepdims=True)
        return self.p_WC.copy(), d_W


def look_at(p_WC, target_W, up_W=(0.0, 0.0, 1.0)) -> np.ndarray:
    """X_WC of a camera at p_WC looking at target_W (+z forward, +y down, +x right).

    A helper for tests and synthetic scenes; `up_W` must not be parallel to the view axis.
    """
    p = np.asarray(p_WC, float)
    z = np.asarray(target_W, float) - p
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up_W, float))   # right = forward x up
    if np.linalg.norm(x) < 1e-9:
        raise BaltazarError("look_at: the up vector is parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)                          # down
    X = np.eye(4)
    X[:3, :3] = np.column_stack([x, y, z])
    X[:3, 3] = p
    return X
