"""The emulated ACU firmware: integer-only, one sample at a time (see ``intcal`` for the
Q-format table and ``fixedpoint`` for the C semantics it emulates).

Names are imported lazily (PEP 562) so that ``firmware_model.edr`` loads without numba."""

from importlib import import_module

_NAMES = {
    "TRACE_FIELDS": "engine",
    "ReferenceEngine": "engine",
    "FastEngine": "fast",
    "FirmwareResult": "result",
    "IntCalibration": "intcal",
    "to_int_calibration": "intcal",
    "run_pulse": "runner",
    "sample_for_module": "runner",
}
__all__ = sorted(_NAMES)


def __getattr__(name: str):
    if name in _NAMES:
        return getattr(import_module(f".{_NAMES[name]}", __name__), name)
    raise AttributeError(name)
