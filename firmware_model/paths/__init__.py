"""Algorithm paths of the firmware, one module each, with one small interface:

* ``reset()``: clear the event state at wake-up (windows that run continuously keep theirs);
* ``push(a)``: (windowed paths) take the corrected sample every sample, asleep or awake;
* ``step(a, dv, d) -> bool``: (awake only) the path's condition at this sample;
* ``value``: the path's metric at the last step, an integer (for the trace).

A path on the upfront satellite (``FirmwarePath.sensor == "upfront"``) gets the satellite's
sample as ``a`` (the central ``dv`` and ``d`` still), and the engine ANDs its condition with
the satellite's health.

The engine (``firmware_model.engine``) composes them; each reads only its calibration slice.
"""

from .bit import BitPath
from .few import FewPath
from .guard import CurveLengthGuard
from .mwa import MwaPath
from .red import RedPath
from .safing import SafingPath
from .sts import StsPath
from .ufs import UfsPath

__all__ = [
    "BitPath",
    "CurveLengthGuard",
    "FewPath",
    "MwaPath",
    "RedPath",
    "SafingPath",
    "StsPath",
    "UfsPath",
]
