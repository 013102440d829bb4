"""Side-impact pulses in the module's vehicle frame.

``sensing.side_impact`` writes its pulses on the lateral line of the struck side, positive in
the intrusion direction (``y`` the body at the module, ``sat_struck`` the struck side's
B-pillar). The module reads vehicle axes: Y positive to the left (the primer), a satellite on
each B-pillar. ``vehicle_frame`` maps one to the other:

* struck on the left (intrusion = vehicle -Y): ``y = -y_intrusion``, ``sat_left =
  -sat_struck``; struck on the right: ``y = +y_intrusion``, ``sat_right = +sat_struck``;
* the far side's satellite reads the body's lateral acceleration (the far pillar is on the
  body, away from the crush: the one-line model has nothing better; a limit, stated);
* ``door_struck`` (the struck door's cavity pressure, kPa) becomes that side's ``door_left`` or
  ``door_right``; the far door reads 0 kPa.
"""

from __future__ import annotations

import numpy as np

from .errors import PulseDataError
from .pulse import Pulse

INTRUSION_CHANNELS = ("y", "sat_struck")


def vehicle_frame(pulse: Pulse) -> Pulse:
    """The side pulse ``pulse`` (intrusion-positive) with channels ``y``, ``sat_left``,
    ``sat_right`` in the vehicle frame; a pulse already in it is returned as it is."""
    if "sat_struck" not in pulse.channel_names:
        return pulse
    if pulse.extra.get("sign") != "intrusion-positive" or "struck_side" not in pulse.extra:
        raise PulseDataError(
            f"{pulse.meta.name}: a sat_struck channel needs extra['sign'] = 'intrusion-positive'"
            " and extra['struck_side'] (which side was struck)"
        )
    side = pulse.extra["struck_side"]
    if side not in ("left", "right"):
        raise PulseDataError(f"{pulse.meta.name}: struck_side {side!r} is not left or right")
    sign = -1.0 if side == "left" else 1.0  # intrusion direction in vehicle Y
    y = sign * pulse.channel("y")
    struck = sign * pulse.channel("sat_struck")
    left, right = (struck, y) if side == "left" else (y, struck)
    rows, names = [y, left, right], ["y", "sat_left", "sat_right"]
    if "door_struck" in pulse.channel_names:
        # a pressure has no direction: the struck door's as it is, the far door's cavity is
        # untouched (0 kPa)
        door = pulse.channel("door_struck")
        far = np.zeros_like(door)
        rows += [door, far] if side == "left" else [far, door]
        names += ["door_left", "door_right"]
    extra = dict(pulse.extra, sign="vehicle-frame", frame_note="far satellite = body Y")
    return Pulse(
        np.vstack(rows),
        pulse.fs_hz,
        pulse.meta,
        t0_index=pulse.t0_index,
        channel_names=tuple(names),
        extra=extra,
    )
