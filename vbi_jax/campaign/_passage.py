"""The passage window of a campaign: the arrival times for which its earthquake shakes the deck while the
train is on it (`passage_window`), and the line a campaign prints at its start (`passage_window_text`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # annotations only: the inputs come from `prepare`
    from ._chunks import CampaignInputs


def passage_window(inputs: CampaignInputs, speeds_kmh) -> tuple[float, float, float]:
    """The arrival times for which a campaign's earthquake shakes the deck while the train is on it.

    The shaking lasts `[ground] duration_s` from its arrival; the train is on the deck from t = 0 (the first
    axle at the deck entry) until its last axle leaves (`CoupledSystem.passage_time` at the scenario's
    speed: the deck's length along the track plus the train's, from its first axle to its last, over the
    speed), or until `[run] t_end` when that is set. The same bounds as `arrival_problems`.

    Arguments:
        inputs: the campaign's set-up (`prepare`).
        speeds_kmh: the scenarios' train speeds (km/h; not finite or not positive ones are left out).

    Returns:
        (earliest arrival, latest arrival at the fastest speed, latest arrival at the slowest speed), s;
        the two latest are equal with one speed or a `[run] t_end`.
    """
    base = inputs.system
    speeds = np.asarray(speeds_kmh, dtype=float) / 3.6
    speeds = speeds[np.isfinite(speeds) & (speeds > 0)]
    if not speeds.size:
        speeds = np.asarray([float(base.train.speed)])
    if inputs.t_end_fixed:
        latest = (float(inputs.t_end_fixed),) * 2
    else:
        length = float(base.passage_time()) * float(base.train.speed)  # the passage's track length, m
        latest = (length / float(speeds.max()), length / float(speeds.min()))
    return -float(inputs.duration_s), latest[0], latest[1]


def passage_window_text(inputs: CampaignInputs, speeds_kmh) -> str:
    """The line a campaign prints at its start: its `passage_window`.

    Arguments:
        inputs, speeds_kmh: as `passage_window`.

    Returns:
        "passage window: arrivals in [a, b] s put the shaking on the deck while the train crosses (...)".
    """
    low, fast, slow = passage_window(inputs, speeds_kmh)
    v = np.asarray(speeds_kmh, dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    v = v if v.size else np.asarray([float(inputs.system.train.speed) * 3.6])
    if inputs.t_end_fixed:
        high, why = f"{slow:.4g}", f"the run ends at [run] t_end = {slow:g} s"
    elif abs(slow - fast) < 1e-9:
        high, why = f"{slow:.4g}", f"the last axle leaves the deck at {slow:.4g} s at {v.max():g} km/h"
    else:
        high = f"{fast:.4g} .. {slow:.4g}"
        why = f"the last axle leaves the deck at {fast:.4g} s at {v.max():g} km/h, {slow:.4g} s at {v.min():g} km/h"
    return (
        f"passage window: arrivals in [{low:g}, {high}] s put the shaking on the deck while the train crosses "
        f"(t = 0: first axle at the deck entry; {why}; the shaking lasts [ground] duration_s = {-low:g} s)"
    )
