"""Child of the power-loss test: an emulated node (engine + EDR recorder) recording events on
the virtual bus, over and over, until it is killed. Prints 'ready' once the image holds its
first locked record."""

import sys

from can_replay.session import ReplayOptions, replay_pulse
from sensing import library_pulse
from sensing.calibration import load_calibration

cal = load_calibration()
img = sys.argv[1]
pulses = [
    library_pulse("frontal-30mph"),
    library_pulse("frontal-8mph"),
    library_pulse("odb40-40mph"),
]
first = True
i = 0
while True:
    replay_pulse(
        pulses[i % 3],
        cal,
        {"interface": "virtual", "channel": "pl"},
        ReplayOptions(realtime=False, edr_out=img, settle_s=5),
    )
    if first:
        print("ready", flush=True)
        first = False
    i += 1
