"""The vehicle's DOF layout has one home, `vbi_jax.vehicle.dofs`: its names agree with the layout the
kinematics use, and no module indexes the 38-vector by literal offsets."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from vbi_jax.vehicle import dofs
from vbi_jax.vehicle._bodies import _POSE_INDEX

PACKAGE = Path(__file__).resolve().parents[1] / "vbi_jax"


def test_layout_names_are_consistent():
    assert dofs.N_DOF == 6 * 3 + 5 * 4 == 38
    names = (
        [dofs.car_body_dof(a) for a in dofs.BODY_AXES]
        + [dofs.bogie_dof(b, a) for b in range(2) for a in dofs.BODY_AXES]
        + [dofs.wheelset_dof(w, a) for w in range(4) for a in dofs.WHEELSET_AXES]
    )
    assert names == list(range(38))  # every DOF named exactly once, in order
    q = np.arange(38.0)
    np.testing.assert_array_equal(q[dofs.WHEELSET_Y], [dofs.wheelset_dof(w, "y") for w in range(4)])
    np.testing.assert_array_equal(q[dofs.WHEELSET_YAW], [dofs.wheelset_dof(w, "yaw") for w in range(4)])
    np.testing.assert_array_equal(dofs.wheelset_poses(q)[2], dofs.wheelset_dofs(2))
    np.testing.assert_array_equal(dofs.sprung_poses(q)[1], dofs.bogie_dofs(0))
    np.testing.assert_array_equal(dofs.WHEEL_ROWS[5], dofs.wheelset_dofs(2))  # wheel 5: wheelset 2, right
    # the kinematics' pose table reads the same indices (the wheelset's pitch slot is no DOF)
    assert _POSE_INDEX[0, 3] == dofs.car_body_dof("roll") and _POSE_INDEX[2, 5] == dofs.bogie_dof(1, "yaw")
    assert _POSE_INDEX[6, 1] == dofs.wheelset_dof(3, "y") and _POSE_INDEX[4, 4] == -1


# literal offsets into the 38-vector (or into its derivative stacked after it) as the code used to write them
_LITERALS = [
    r"\b1[89]\s*::\s*5\b",
    r"\b2[0-2]\s*::\s*5\b",
    r"\b18\s*\+\s*5\b",
    r"\[\s*:\s*18\s*\]",
    r"\[\s*18\s*:\s*\]",
    r"qv(_dot)?\[\s*:\s*,\s*:?\s*\d",
    r"N_DOF\s*\+\s*\d",
    r"q\[\s*\d+\s*\]\s*\*\*",
]


def test_no_dof_literal_outside_the_dof_module():
    hits = []
    for path in PACKAGE.rglob("*.py"):
        if path.name == "_dofs.py":
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#")[0]
            if any(re.search(p, code) for p in _LITERALS):
                hits.append(f"{path.relative_to(PACKAGE.parent)}:{i}: {line.strip()}")
    assert not hits, "index the vehicle DOFs through vbi_jax.vehicle.dofs:\n" + "\n".join(hits)
