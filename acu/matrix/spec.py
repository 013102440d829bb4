"""Matrix specifications in TOML, validated on load (errors name the case and the key).

[matrix]
name = "default"
calibration = "default"        # or a path to a calibration TOML
belt = "unbelted"              # default for the cases

[[case]]
name = "frontal-30mph"
pulse = "frontal-30mph"        # a library pulse ...
params = { speed_kmh = 48.3, stiffness = 1.0, seed = 3 }   # ... with generator parameters
expected = "must-fire"         # must-fire | must-not-fire | may-fire
belt = "unbelted"              # optional
required_ms = 20.0             # optional: overrides the 5 in - 30 ms rule

[[case]]
name = "nhtsa-10146-093"
file = "nhtsa:v10146.093"      # a crash-test file; "nhtsa:" = the NHTSA data folder
polarity = "file"              # "file" (the importer's convention) or "inverted"
optional = true                # skipped, with a message, where the file is absent
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from sensing.errors import AcuError
from sensing.io import nhtsa_dir
from sensing.library import LIBRARY

EXPECTED = ("must-fire", "must-not-fire", "may-fire")
BELTS = ("unbelted", "belted")
CASE_KEYS = {
    "name",
    "pulse",
    "params",
    "file",
    "polarity",
    "expected",
    "belt",
    "required_ms",
    "optional",
    "channel",
}
PARAM_KEYS = {"speed_kmh", "stiffness", "seed", "severity"}


class MatrixSpecError(AcuError, ValueError):
    def __init__(self, where: str, message: str) -> None:
        self.where = where
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True)
class Case:
    name: str
    expected: str
    belt: str = "unbelted"
    pulse: str | None = None
    params: dict = field(default_factory=dict)
    file: str | None = None
    polarity: str = "file"
    required_ms: float | None = None
    optional: bool = False

    @property
    def kind(self) -> str:
        if self.pulse:
            return LIBRARY[self.pulse].kind
        return "crash-test"

    def file_path(self) -> Path | None:
        if self.file is None:
            return None
        if self.file.startswith("nhtsa:"):
            return nhtsa_dir() / self.file[len("nhtsa:") :]
        return Path(self.file)

    def to_dict(self) -> dict:
        return {k: v for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class MatrixSpec:
    name: str
    calibration: str
    cases: tuple[Case, ...]
    skipped: tuple[str, ...] = ()


def _case(i: int, raw: dict, default_belt: str) -> Case:
    where = f"case {i + 1}" + (f" ({raw['name']})" if isinstance(raw.get("name"), str) else "")
    for k in raw:
        if k not in CASE_KEYS:
            raise MatrixSpecError(
                f"{where}.{k}", f"unknown key (known: {', '.join(sorted(CASE_KEYS))})"
            )
    name = raw.get("name")
    if not isinstance(name, str) or not name:
        raise MatrixSpecError(f"{where}.name", "missing or not a string")
    expected = raw.get("expected")
    if expected not in EXPECTED:
        raise MatrixSpecError(f"{where}.expected", f"must be one of {EXPECTED}, got {expected!r}")
    belt = raw.get("belt", default_belt)
    if belt not in BELTS:
        raise MatrixSpecError(f"{where}.belt", f"must be one of {BELTS}")
    pulse, file = raw.get("pulse"), raw.get("file")
    if (pulse is None) == (file is None):
        raise MatrixSpecError(where, "give exactly one of 'pulse' (library) or 'file'")
    if pulse is not None and pulse not in LIBRARY:
        raise MatrixSpecError(f"{where}.pulse", f"no library pulse {pulse!r}")
    params = raw.get("params", {})
    if not isinstance(params, dict):
        raise MatrixSpecError(f"{where}.params", "must be a table")
    for k, v in params.items():
        if k not in PARAM_KEYS:
            raise MatrixSpecError(
                f"{where}.params.{k}", f"unknown parameter (known: {', '.join(sorted(PARAM_KEYS))})"
            )
        if isinstance(v, bool) or not isinstance(v, int | float) or v < 0:
            raise MatrixSpecError(
                f"{where}.params.{k}", f"must be a non-negative number, got {v!r}"
            )
    if params and file is not None:
        raise MatrixSpecError(f"{where}.params", "parameters apply to library pulses only")
    req = raw.get("required_ms")
    if req is not None and (isinstance(req, bool) or not isinstance(req, int | float) or req <= 0):
        raise MatrixSpecError(
            f"{where}.required_ms", f"must be a positive number of ms, got {req!r}"
        )
    polarity = raw.get("polarity", "file")
    if polarity not in ("file", "inverted"):
        raise MatrixSpecError(f"{where}.polarity", "must be 'file' or 'inverted'")
    optional = raw.get("optional", False)
    if not isinstance(optional, bool):
        raise MatrixSpecError(f"{where}.optional", "must be true or false")
    return Case(
        name,
        expected,
        belt,
        pulse,
        dict(params),
        file,
        polarity,
        None if req is None else float(req),
        optional,
    )


def spec_from_dict(data: dict, source: str = "<spec>") -> MatrixSpec:
    if not isinstance(data, dict):
        raise MatrixSpecError(source, "not a table")
    for k in data:
        if k not in ("matrix", "case"):
            raise MatrixSpecError(f"{source}: {k}", "unknown section (known: matrix, case)")
    m = data.get("matrix", {})
    if not isinstance(m, dict):
        raise MatrixSpecError("matrix", "must be a table")
    for k in m:
        if k not in ("name", "calibration", "belt"):
            raise MatrixSpecError(f"matrix.{k}", "unknown key (known: name, calibration, belt)")
    belt = m.get("belt", "unbelted")
    if belt not in BELTS:
        raise MatrixSpecError("matrix.belt", f"must be one of {BELTS}")
    raw_cases = data.get("case", [])
    if not isinstance(raw_cases, list) or not raw_cases:
        raise MatrixSpecError(source, "no [[case]] entries")
    cases, skipped, seen = [], [], set()
    for i, raw in enumerate(raw_cases):
        if not isinstance(raw, dict):
            raise MatrixSpecError(f"case {i + 1}", "must be a table")
        c = _case(i, raw, belt)
        if c.name in seen:
            raise MatrixSpecError(f"case {i + 1} ({c.name}).name", "duplicate case name")
        seen.add(c.name)
        p = c.file_path()
        if p is not None and not p.exists():
            if c.optional:
                skipped.append(f"{c.name}: {p} not found (optional case skipped)")
                continue
            raise MatrixSpecError(f"case {i + 1} ({c.name}).file", f"{p} not found")
        cases.append(c)
    return MatrixSpec(
        str(m.get("name", "unnamed")),
        str(m.get("calibration", "default")),
        tuple(cases),
        tuple(skipped),
    )


def load_spec(path: str | Path | None = None) -> MatrixSpec:
    """Load a matrix TOML; ``None`` loads the default matrix shipped in the package."""
    if path is None:
        text = resources.files("acu").joinpath("data/default_matrix.toml").read_text()
        source = "default_matrix.toml"
    else:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise MatrixSpecError(str(path), f"cannot read: {e}") from None
        source = str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise MatrixSpecError(source, f"not valid TOML: {e}") from None
    return spec_from_dict(data, source)


# ---- the default matrix -------------------------------------------------------------------------

EXTRA_SPEEDS_MPH = {"frontal": (18, 22, 28), "pole": (35,), "odb40": (30,), "angular30": (25,)}
NHTSA_CASES = (
    (
        "nhtsa-10146-093",
        "nhtsa:v10146.093",
        "must-fire",
        "NCAP 57 km/h rigid barrier: air bags deployed",
    ),
    ("nhtsa-10146-094", "nhtsa:v10146.094", "must-fire", "the same test, right crossmember"),
    (
        "nhtsa-7292-145",
        "nhtsa:v07292.145",
        "may-fire",
        "113 km/h no rail overlap: a hard edge case",
    ),
    ("nhtsa-7292-271", "nhtsa:v07292.271", "may-fire", "the struck car of the same test"),
)


def default_spec_toml() -> str:
    """The text of ``acu/data/default_matrix.toml`` (a test checks that the shipped file equals it)."""
    import tomli_w

    from sensing.kinematics import MPH
    from sensing.library import expected_class

    cases = [{"name": e.name, "pulse": e.name, "expected": e.expected} for e in LIBRARY.values()]
    for kind, speeds in EXTRA_SPEEDS_MPH.items():
        base = next(e.name for e in LIBRARY.values() if e.kind == kind)
        for mph in speeds:
            kmh = round(mph * MPH * 3.6, 2)
            cases.append(
                {
                    "name": f"{kind}-{mph}mph",
                    "pulse": base,
                    "params": {"speed_kmh": kmh},
                    "expected": expected_class(kind, kmh),
                }
            )
    for name, f, exp, _note in NHTSA_CASES:
        cases.append({"name": name, "file": f, "expected": exp, "optional": True})
    return tomli_w.dumps(
        {"matrix": {"name": "default", "calibration": "default", "belt": "unbelted"}, "case": cases}
    )
