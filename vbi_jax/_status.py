"""The statuses of a run or a campaign's scenario: one bit each, with its message.

A result's `status` is a bit set of `Status` members (0: ok). The values are stored in the campaign's
results (column `status`), so they never change meaning.
"""

from __future__ import annotations

import enum


class Status(enum.IntFlag):
    """Why a run or a scenario is flagged; members combine as bits (`Status.DRIFT | Status.CONTACT_LOSS`).

    - `NONFINITE`: a state or wheel load became non-finite;
    - `DRIFT`: the contact constraint's residual |g_N| exceeded the drift tolerance;
    - `SOLVER`: the adaptive solver failed (step-size collapse or too many steps);
    - `CONTACT_LOSS`: a wheel lost contact (normal force <= 0);
    - `INPUT`: the scenario was refused before compute (its reason is in the results' `status_text`);
    - `GRADIENT`: a gradient column of the scenario is not finite;
    - `BEFORE_EARTHQUAKE`: a wheel lost contact or a derailment or offload limit was exceeded on the deck
      before the earthquake arrived (the train's own running, not an earthquake effect; counted apart).
    """

    OK = 0
    NONFINITE = 1
    DRIFT = 2
    SOLVER = 4
    CONTACT_LOSS = 8
    INPUT = 16
    GRADIENT = 32
    BEFORE_EARTHQUAKE = 64

    @property
    def message(self) -> str:
        """The member's text (`"ok"` for `OK`)."""
        return _MESSAGES[self]


_MESSAGES = {
    Status.OK: "ok",
    Status.NONFINITE: "non-finite state",
    Status.DRIFT: "constraint drift above tolerance",
    Status.SOLVER: "solver failure (step-size collapse or too many steps)",
    Status.CONTACT_LOSS: "loss of wheel-rail contact (normal force <= 0)",
    Status.INPUT: "input rejected before compute",
    Status.GRADIENT: "non-finite gradient",
    Status.BEFORE_EARTHQUAKE: "contact loss or limit exceeded before the earthquake arrived",
}


def status_text(status: int) -> str:
    """The messages of the run's bits in the bit set `status`, joined by "; " (`"ok"` for none of them).

    Arguments:
        status: a bit set of `Status` members (an int).

    Returns:
        The text (`"ok"` for 0); the campaign's own bits (`INPUT`, `GRADIENT`) are not spelled here: an input rejection
        carries its own reason, and the gradient flag is appended by the campaign.
    """
    status = int(status)
    if status == 0:
        return "ok"
    return "; ".join(
        m.message
        for m in (Status.NONFINITE, Status.DRIFT, Status.SOLVER, Status.CONTACT_LOSS, Status.BEFORE_EARTHQUAKE)
        if status & m
    )


def run_status(*, nonfinite=False, drift=False, solver=False, contact_loss=False, before_earthquake=False):
    """The status bit set of a run from its flags (booleans, NumPy or traced JAX scalars).

    Arguments:
        nonfinite, drift, solver, contact_loss, before_earthquake: whether each condition occurred.

    Returns:
        An integer array (or int) of the `Status` bits set.
    """
    import jax.numpy as jnp  # here, not at the top: `vbi-jax --help` imports this module without JAX

    return (
        jnp.where(nonfinite, int(Status.NONFINITE), 0)
        | jnp.where(drift, int(Status.DRIFT), 0)
        | jnp.where(solver, int(Status.SOLVER), 0)
        | jnp.where(contact_loss, int(Status.CONTACT_LOSS), 0)
        | jnp.where(before_earthquake, int(Status.BEFORE_EARTHQUAKE), 0)
    )
