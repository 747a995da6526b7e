"""Named indices of the 38-DOF vehicle: the one place that knows the layout of the state vector.

**Layout** (38): car body (0:6), front bogie (6:12), rear bogie (12:18), each (x, y, z, roll, pitch, yaw);
then wheelsets 1-4 from the front (18 + 5 w : 23 + 5 w), each (x, y, z, roll, yaw) (the wheelset's pitch is
its rolling angle s / r_w, not a DOF). **Wheels** (8): k = 2 w + side, side 0 the left wheel (+ y side),
1 the right one.

Use the names (`CAR_BODY`, `wheelset_dof(w, "y")`, `WHEELSET_Y`, ...) instead of literal offsets, so
that code reads in the field's words and a change of layout is made here only.
"""

from __future__ import annotations

import numpy as np

N_DOF = 38
N_WHEELSETS = 4
N_WHEELS = 8
N_BOGIES = 2
#: rigid bodies: car body, 2 bogies, 4 wheelsets
N_BODIES = 1 + N_BOGIES + N_WHEELSETS

BODY_AXES = ("x", "y", "z", "roll", "pitch", "yaw")
WHEELSET_AXES = ("x", "y", "z", "roll", "yaw")
BODY_DOFS = len(BODY_AXES)  # 6 per car body / bogie
WHEELSET_DOFS_PER = len(WHEELSET_AXES)  # 5 per wheelset

CAR_BODY = slice(0, BODY_DOFS)
BOGIES = slice(BODY_DOFS, BODY_DOFS * (1 + N_BOGIES))
#: car body and bogies: the 18 DOFs of the 3 six-DOF bodies
SPRUNG = slice(0, BODY_DOFS * (1 + N_BOGIES))
WHEELSET_START = BODY_DOFS * (1 + N_BOGIES)  # 18
WHEELSETS = slice(WHEELSET_START, N_DOF)


def _body_axis(axis: str) -> int:
    try:
        return BODY_AXES.index(axis)
    except ValueError:
        raise ValueError(f"expected a body axis in {BODY_AXES}, got {axis!r}") from None


def _wheelset_axis(axis: str) -> int:
    try:
        return WHEELSET_AXES.index(axis)
    except ValueError:
        raise ValueError(f"expected a wheelset axis in {WHEELSET_AXES}, got {axis!r}") from None


def car_body_dof(axis: str) -> int:
    """Index of the car body's `axis` ("x", "y", "z", "roll", "pitch", "yaw") in the 38-vector."""
    return _body_axis(axis)


def bogie_dof(bogie: int, axis: str) -> int:
    """Index of bogie `bogie`'s (0 front, 1 rear) `axis` in the 38-vector."""
    if not 0 <= bogie < N_BOGIES:
        raise ValueError(f"expected bogie 0 or 1, got {bogie!r}")
    return BODY_DOFS * (1 + bogie) + _body_axis(axis)


def bogie_dofs(bogie: int) -> np.ndarray:
    """Indices of bogie `bogie`'s 6 DOFs (x, y, z, roll, pitch, yaw)."""
    return BODY_DOFS * (1 + bogie) + np.arange(BODY_DOFS)


def wheelset_dof(wheelset: int, axis: str) -> int:
    """Index of wheelset `wheelset`'s (0-3 from the front) `axis` ("x", "y", "z", "roll", "yaw")."""
    if not 0 <= wheelset < N_WHEELSETS:
        raise ValueError(f"expected a wheelset in 0..3, got {wheelset!r}")
    return WHEELSET_START + WHEELSET_DOFS_PER * wheelset + _wheelset_axis(axis)


def wheelset_dofs(wheelset: int) -> np.ndarray:
    """Indices of wheelset `wheelset`'s (x, y, z, roll, yaw) in the 38-vector."""
    return WHEELSET_START + WHEELSET_DOFS_PER * wheelset + np.arange(WHEELSET_DOFS_PER)


def _wheelset_axis_slice(axis: str) -> slice:
    return slice(WHEELSET_START + _wheelset_axis(axis), N_DOF, WHEELSET_DOFS_PER)


#: one axis of all 4 wheelsets, e.g. `q[..., WHEELSET_X]` (..., 4)
WHEELSET_X = _wheelset_axis_slice("x")
WHEELSET_Y = _wheelset_axis_slice("y")
WHEELSET_Z = _wheelset_axis_slice("z")
WHEELSET_ROLL = _wheelset_axis_slice("roll")
WHEELSET_YAW = _wheelset_axis_slice("yaw")

#: the wheelset of each wheel (8,) and each wheel's side sign (+1 left, -1 right)
WHEELSET_OF_WHEEL = np.repeat(np.arange(N_WHEELSETS), 2)
SIDE_SIGN = np.array([1.0, -1.0] * N_WHEELSETS)
#: (8, 5): each wheel's wheelset DOFs; (20,): all wheelset DOFs
WHEEL_ROWS = np.stack([wheelset_dofs(w) for w in WHEELSET_OF_WHEEL])
WHEELSET_ROWS = np.arange(WHEELSET_START, N_DOF)


def sprung_poses(q):
    """Car body and bogies, (..., 3, 6): each (x, y, z, roll, pitch, yaw)."""
    return q[..., SPRUNG].reshape(q.shape[:-1] + (1 + N_BOGIES, BODY_DOFS))


def wheelset_poses(q):
    """The 4 wheelsets, (..., 4, 5): each (x, y, z, roll, yaw)."""
    return q[..., WHEELSETS].reshape(q.shape[:-1] + (N_WHEELSETS, WHEELSET_DOFS_PER))


__all__ = [
    "BODY_AXES",
    "BOGIES",
    "CAR_BODY",
    "N_BODIES",
    "N_BOGIES",
    "N_DOF",
    "N_WHEELS",
    "N_WHEELSETS",
    "SIDE_SIGN",
    "SPRUNG",
    "WHEELSETS",
    "WHEELSET_AXES",
    "WHEELSET_OF_WHEEL",
    "WHEELSET_ROLL",
    "WHEELSET_ROWS",
    "WHEELSET_START",
    "WHEELSET_X",
    "WHEELSET_Y",
    "WHEELSET_YAW",
    "WHEELSET_Z",
    "WHEEL_ROWS",
    "bogie_dof",
    "bogie_dofs",
    "car_body_dof",
    "sprung_poses",
    "wheelset_dof",
    "wheelset_dofs",
    "wheelset_poses",
]
