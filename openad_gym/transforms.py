"""Frames, look-at, quaternions and the gripper's yaw convention, in one place (numpy and MuJoCo's math).

Conventions used throughout the envs, the perception and the agents:

- A **frame** is ``(pos, mat)``: its origin in the world and a (3, 3) rotation whose columns are
  its axes in the world. World points ``p`` are ``(p - pos) @ mat`` in the frame; frame points
  ``q`` are ``q @ mat.T + pos`` in the world. The object frame (a body's ``xpos`` / ``xmat``) and
  the camera frame (``cam_xpos`` / ``cam_xmat``) are both such frames.
- A **MuJoCo camera** looks down its -z axis with y up; :func:`look_at_mat` gives the rotation of
  a camera at ``pos`` looking at ``target`` (world z up), :func:`look_at_quat` its quaternion.
- The **tool yaw** of the top-down gripper: at yaw ``t`` the tool frame is
  ``Rz(t) @ diag(-1, 1, -1)`` (tool z points down, tool x along world ``(-cos t, -sin t, 0)``);
  the fingers close along the tool y axis, world ``(-sin t, cos t, 0)``. The observation's
  ``tcp_yaw`` is ``(cos t, sin t)``.
- Quaternions are ``(w, x, y, z)``, as in MuJoCo; a rotation matrix becomes one by MuJoCo's own
  ``mju_mat2Quat`` (:func:`mat_to_quat`), the package's one conversion.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

_UP = np.array([0.0, 0.0, 1.0])
_FLIP = np.diag([-1.0, 1.0, -1.0])  # the top-down tool at yaw 0, in the world


# Frames -------------------------------------------------------------------------------------------
def world_to_frame(points: np.ndarray, pos: np.ndarray, mat: np.ndarray) -> np.ndarray:
    """World points (N, 3) into the frame with origin ``pos`` and axes ``mat`` (columns, or 9 row-major)."""
    return (np.asarray(points, dtype=np.float64) - pos) @ np.asarray(mat, dtype=np.float64).reshape(3, 3)


def frame_to_world(points: np.ndarray, pos: np.ndarray, mat: np.ndarray) -> np.ndarray:
    """Points (N, 3) of the frame ``(pos, mat)`` into the world."""
    return np.asarray(points, dtype=np.float64) @ np.asarray(mat, dtype=np.float64).reshape(3, 3).T + pos


world_to_object = world_to_frame
"""World points into a body's (the object's) frame: ``(p - xpos) @ xmat``."""
object_to_world = frame_to_world
"""Object-frame points into the world."""
camera_to_world = frame_to_world
"""Camera-frame points into the world (``cam_pos``, ``cam_mat``)."""


def relative_frame(outer_pos: np.ndarray, outer_mat: np.ndarray, pos: np.ndarray,
                   mat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(rot, off)`` mapping points of the frame ``(pos, mat)`` into the frame ``(outer_pos,
    outer_mat)`` in one affine map: ``q_outer = q @ rot.T + off``."""
    return outer_mat.T @ mat, outer_mat.T @ (pos - outer_pos)


# Rotations ----------------------------------------------------------------------------------------
def mat_to_quat(mat: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (MuJoCo's own ``mju_mat2Quat``)."""
    out = np.zeros(4)
    mujoco.mju_mat2Quat(out, np.ascontiguousarray(mat, dtype=np.float64).ravel())
    return out


def yaw_quat(yaw: float) -> np.ndarray:
    """Quaternion of a rotation by ``yaw`` radians about the world z axis."""
    return np.array([np.cos(yaw / 2.0), 0.0, 0.0, np.sin(yaw / 2.0)])


def rot_z(yaw: float) -> np.ndarray:
    """Rotation matrix by ``yaw`` radians about the world z axis."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped into [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


# Look-at ------------------------------------------------------------------------------------------
def look_at_mat(pos: np.ndarray, target: np.ndarray, up: np.ndarray = _UP) -> np.ndarray:
    """World rotation (columns x, y, z) of a MuJoCo camera at ``pos`` looking at ``target``
    (camera -z forward, y up; straight down or up, x is world x)."""
    back = np.asarray(pos, dtype=np.float64) - np.asarray(target, dtype=np.float64)
    norm = np.linalg.norm(back)
    if norm < 1e-9:
        raise ValueError(f"camera position {pos} and target {target} coincide")
    z = back / norm
    x = np.cross(up, z)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0])
    x = x / np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def look_at_quat(pos: np.ndarray, target: np.ndarray, up: np.ndarray = _UP) -> np.ndarray:
    """Quaternion (w, x, y, z) of :func:`look_at_mat`."""
    return mat_to_quat(look_at_mat(pos, target, up))


# The gripper's yaw --------------------------------------------------------------------------------
def tool_yaw(tool_mat: np.ndarray) -> float:
    """Yaw (rad) of the top-down tool frame ``tool_mat`` (3, 3) (see the module doc)."""
    m = tool_mat if tool_mat.ndim == 2 else tool_mat.reshape(3, 3)
    x = m[:, 0]
    if x[0] * x[0] + x[1] * x[1] < 0.25:  # tool x near vertical: a horizontal (side-grasp) tool,
        return math.atan2(-m[0, 1], m[1, 1])  # whose yaw is that of its closing axis (-sin, cos, 0)
    return math.atan2(-x[1], -x[0])


def tool_rotation(yaw: float) -> np.ndarray:
    """Rotation (3, 3) from the top-down tool frame at ``yaw`` to the world."""
    return rot_z(yaw) @ _FLIP


def tool_rotation_cs(cos_sin: np.ndarray) -> np.ndarray:
    """:func:`tool_rotation` from the observation's ``tcp_yaw`` (cos, sin), normalised first."""
    c, s = float(cos_sin[0]), float(cos_sin[1])
    n = math.hypot(c, s) or 1.0
    c, s = c / n, s / n
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ _FLIP


def yaw_of_cs(cos_sin: np.ndarray | None) -> float:
    """The yaw of an observation's ``tcp_yaw`` (cos, sin); 0 without one."""
    return float(math.atan2(cos_sin[1], cos_sin[0])) if cos_sin is not None else 0.0


def closing_axis(yaw: float) -> np.ndarray:
    """World direction the fingers close along at tool yaw ``yaw``."""
    return np.array([-np.sin(yaw), np.cos(yaw), 0.0])
