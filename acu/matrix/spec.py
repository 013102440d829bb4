"""Matrix specifications in TOML, validated on load (errors name the case and the key).

[matrix]
name = "default"
calibration = "default"        # or a path to a calibration TOML
belt = "unbelted"              # default for the cases
margin = true                  # optional: must-fire cases need margin >= max(2 ms, 10 % of RTTF)

[[case]]
name = "frontal-30mph"
pulse = "frontal-30mph"        # a library pulse ...
params = { speed_kmh = 48.3, stiffness = 1.0, seed = 3 }   # ... with generator parameters
expected = "must-fire"         # must-fire | must-not-fire | may-fire
belt = "unbelted"              # optional
required_ms = 20.0             # optional: overrides the 5 in - 30 ms rule
margin = false                 # optional: this case need only fire by its required time

[[case]]
name = "nhtsa-10146-093"
file = "nhtsa:v10146.093"      # a crash-test file; "nhtsa:" = the NHTSA data folder
polarity = "file"              # "file" (the format's), "inverted", "j211", "decel-positive"
optional = true                # skipped, with a message, where the file is absent

Every field is checked for type and range; an error names the case and the key
(``case 3 (frontal-30mph).params.speed_kmh: must be > 0 and <= 300, got 0``). Ranges:
``required_ms`` finite, > 0 and <= 1000; ``params.speed_kmh`` > 0 .. 300; ``params.stiffness``
0.1 .. 10 (crash pulses only); ``params.severity`` > 0 .. 10 (abuse events only); ``params.seed``
an integer 0 .. 2**63-1. Booleans are not numbers. ``polarity`` and ``optional`` apply to files
only. ``channel`` is rejected: a case always runs the pulse's longitudinal (X) channel.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from sensing.errors import AcuError
from sensing.io import nhtsa_dir
from sensing.library import LIBRARY

EXPECTED = ("must-fire", "must-not-fire", "may-fire")
BELTS = ("unbelted", "belted")
# a file case's polarity: the format's own, the other one, or one named as ``--polarity`` names it
POLARITY_CHOICES = ("file", "inverted", "j211", "decel-positive")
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
    "margin",
}
# Keys that were once accepted and then ignored: rejected with a reason, not a bare "unknown key".
# (A case runs the pulse's longitudinal channel as the module's X input; choosing another channel
# of a file belongs to the importer, not to the matrix.)
REJECTED_KEYS = {
    "channel": "not supported: a case always runs the pulse's longitudinal (X) channel as the "
    "module's X input; remove the key (a lateral channel is not a longitudinal pulse)",
}
# Generator parameters, their plausible ranges and the pulse families that take them. A value
# outside is an error naming the key: a 0 km/h crash divides by zero in the crush model, a
# 10,000 km/h one is no crash test, and a fractional seed is not a seed.
PARAM_KEYS = {"speed_kmh", "stiffness", "seed", "severity"}
PARAM_RANGES: dict[str, tuple[float, float, bool]] = {
    # key: (lowest, highest, lowest allowed?)
    "speed_kmh": (0.0, 300.0, False),
    "stiffness": (0.1, 10.0, True),
    "severity": (0.0, 10.0, False),
    "seed": (0, 2**63 - 1, True),
}
CRASH_PARAMS = {"speed_kmh", "stiffness", "seed"}
ABUSE_PARAMS = {"speed_kmh", "severity", "seed"}
REQUIRED_MS_MAX = 1000.0  # library pulses last 300 ms; a longer required time is a typo
NAME_MAX = 200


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
    margin: bool = False  # held to ``required_margin_ms`` (must-fire only)

    @property
    def kind(self) -> str:
        if self.pulse:
            return generated_kind(self.pulse)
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


def _text(where: str, v: object, what: str = "a non-empty string") -> str:
    """A name-like string: non-empty, bounded, no control characters (they end up in file
    names, JUnit XML and HTML)."""
    if not isinstance(v, str) or not v.strip():
        raise MatrixSpecError(where, f"must be {what}, got {v!r}")
    if len(v) > NAME_MAX:
        raise MatrixSpecError(where, f"longer than {NAME_MAX} characters")
    if any(not ch.isprintable() for ch in v):
        raise MatrixSpecError(where, f"contains a control character: {v!r}")
    return v


def _choice(where: str, v: object, choices: tuple[str, ...]) -> str:
    # isinstance first: a list or table is unhashable and compares oddly with ``in``
    if not isinstance(v, str) or v not in choices:
        raise MatrixSpecError(where, f"must be one of {', '.join(choices)}, got {v!r}")
    return v


def _number(where: str, v: object, lo: float, hi: float, lo_ok: bool, integer: bool = False):
    """A finite number in range; bools (a TOML ``true`` is an ``int`` to Python) are not numbers."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        kind = "an integer" if integer else "a number"
        raise MatrixSpecError(where, f"must be {kind}, got {v!r}")
    if integer and not isinstance(v, int):
        raise MatrixSpecError(where, f"must be an integer, got {v!r}")
    if not math.isfinite(v):
        raise MatrixSpecError(where, f"must be a finite number, got {v!r}")
    if v > hi or v < lo or (v == lo and not lo_ok):
        low = f">= {lo:g}" if lo_ok else f"> {lo:g}"
        raise MatrixSpecError(where, f"must be {low} and <= {hi:g}, got {v!r}")
    return v


def generated_kind(pulse: str) -> str:
    """The kind of a generated pulse: the library's, the multi-mass model's, or an
    approximation's (``sensing.approximations``)."""
    if pulse in LIBRARY:
        return LIBRARY[pulse].kind
    if pulse.startswith(("side-", "roll-")):
        return _lateral_entries()[pulse].kind
    if pulse.startswith("mm-"):
        from sensing.multimass_library import MULTIMASS

        return MULTIMASS[pulse].kind
    from sensing.approximations import parse_name

    return parse_name(pulse).pulse_kind


def _lateral_entries() -> dict:
    """The side and rollover libraries' entries by name."""
    from sensing.rollover_library import ROLLOVER_LIBRARY
    from sensing.side_impact import SIDE_LIBRARY

    return {**SIDE_LIBRARY, **ROLLOVER_LIBRARY}


def _check_generated(where: str, pulse: object) -> None:
    """A library pulse, a multi-mass pulse (``mm-...``) or an approximation name (checked
    without computing it): else a ``MatrixSpecError``."""
    if not isinstance(pulse, str):
        raise MatrixSpecError(where, f"no library pulse {pulse!r}")
    if pulse in LIBRARY:
        return
    if pulse.startswith(("side-", "roll-")):
        if pulse not in _lateral_entries():
            raise MatrixSpecError(where, f"no side or rollover pulse {pulse!r} (acu pulses)")
        return
    if pulse.startswith("mm-"):
        from sensing.multimass_library import MULTIMASS

        if pulse not in MULTIMASS:
            raise MatrixSpecError(where, f"no multi-mass pulse {pulse!r} (acu pulses --multimass)")
        return
    from sensing.approximations import is_approximation_name, parse_name

    if not is_approximation_name(pulse):
        raise MatrixSpecError(where, f"no library pulse {pulse!r}")
    try:
        parse_name(pulse)
    except AcuError as e:
        raise MatrixSpecError(where, str(e)) from None


def _params(where: str, params: object, pulse: str) -> dict:
    if not isinstance(params, dict):
        raise MatrixSpecError(f"{where}.params", "must be a table")
    abuse = LIBRARY[pulse].kind.startswith("abuse")
    takes = ABUSE_PARAMS if abuse else CRASH_PARAMS
    out = {}
    for k, v in params.items():
        if k not in PARAM_KEYS:
            raise MatrixSpecError(
                f"{where}.params.{k}", f"unknown parameter (known: {', '.join(sorted(PARAM_KEYS))})"
            )
        if k not in takes:
            family = "abuse events" if abuse else "crash pulses"
            raise MatrixSpecError(
                f"{where}.params.{k}",
                f"{pulse!r} does not take it ({family} take {', '.join(sorted(takes))})",
            )
        lo, hi, lo_ok = PARAM_RANGES[k]
        out[k] = _number(f"{where}.params.{k}", v, lo, hi, lo_ok, integer=k == "seed")
    return out


def required_margin_ms(required_ms: float | None) -> float:
    """max(2 ms, 10 % of the required time): the calibration's requirement
    (``sensing.calibrate.required_margin_ms``), so a matrix and the search judge alike."""
    from sensing.calibrate import required_margin_ms as requirement

    return requirement(required_ms or 0.0)


def _flag(where: str, v: object) -> bool:
    if not isinstance(v, bool):
        raise MatrixSpecError(where, f"must be true or false, got {v!r}")
    return v


def _case(
    i: int, raw: dict, default_belt: str, default_margin: bool = False, base: Path | None = None
) -> Case:
    where = f"case {i + 1}" + (
        f" ({raw['name']})"
        if isinstance(raw.get("name"), str) and raw["name"].isprintable()
        else ""
    )
    for k in raw:
        if k in REJECTED_KEYS:
            raise MatrixSpecError(f"{where}.{k}", REJECTED_KEYS[k])
        if k not in CASE_KEYS:
            raise MatrixSpecError(
                f"{where}.{k}", f"unknown key (known: {', '.join(sorted(CASE_KEYS))})"
            )
    name = _text(f"{where}.name", raw.get("name"))
    expected = _choice(f"{where}.expected", raw.get("expected"), EXPECTED)
    belt = _choice(f"{where}.belt", raw.get("belt", default_belt), BELTS)
    pulse, file = raw.get("pulse"), raw.get("file")
    if (pulse is None) == (file is None):
        raise MatrixSpecError(where, "give exactly one of 'pulse' (library) or 'file'")
    if pulse is not None:
        _check_generated(f"{where}.pulse", pulse)
    if file is not None:
        file = _text(f"{where}.file", file, "a file path (string)")
        file = _beside(file, base)
    params: dict = {}
    if "params" in raw:
        if file is not None or pulse not in LIBRARY:
            raise MatrixSpecError(f"{where}.params", "parameters apply to library pulses only")
        params = _params(where, raw["params"], pulse)
    req = raw.get("required_ms")
    if req is not None:
        req = float(_number(f"{where}.required_ms", req, 0.0, REQUIRED_MS_MAX, False))
    polarity = _choice(f"{where}.polarity", raw.get("polarity", "file"), POLARITY_CHOICES)
    optional = _flag(f"{where}.optional", raw.get("optional", False))
    # options that only mean something for a file: refuse them on a library pulse rather than
    # accept and ignore them
    if pulse is not None and "polarity" in raw:
        raise MatrixSpecError(f"{where}.polarity", "applies to crash-test files only")
    if pulse is not None and "optional" in raw:
        raise MatrixSpecError(f"{where}.optional", "applies to crash-test files only")
    margin = _flag(f"{where}.margin", raw.get("margin", default_margin))
    if "margin" in raw and expected != "must-fire":
        raise MatrixSpecError(f"{where}.margin", "applies to must-fire cases only")
    margin = margin and expected == "must-fire"
    if pulse is not None:
        _check_class(where, expected, belt, pulse, params)
    return Case(name, expected, belt, pulse, params, file, polarity, req, optional, margin)


def _primer_class(pulse: str, belt: str, params: dict) -> tuple[str, str] | None:
    """The class the primer gives ``pulse`` (for ``belt``), and what it is read from; None
    where no class is known (an approximation of a source that has none).

    Library pulses by their kind and speed; multi-mass, side and rollover entries by the class
    their library gives them (a belted occupant's must-fire from 16 mph BEV, as the library's
    crashes); sled pulses (``halfsine:SPEED:MS``, ...) as a rigid barrier at their delta-V (the
    sled pulse's own convention, ``sensing.approximations.sled_pulse``); an approximation
    (``approx:KIND:SOURCE``) by its source's."""
    from sensing.library import expected_class, expected_class_belted

    by_belt = expected_class_belted if belt == "belted" else expected_class
    if pulse in LIBRARY:
        entry = LIBRARY[pulse]
        kmh = float(params.get("speed_kmh", entry.speed_kmh))
        if entry.kind.startswith("abuse"):
            return "must-not-fire", f"{pulse} (an abuse event)"
        return by_belt(entry.kind, kmh), f"{pulse} at {kmh:g} km/h {belt}"
    if pulse.startswith(("side-", "roll-")):
        entry = _lateral_entries()[pulse]
        return entry.expected, f"{pulse} (its {entry.kind} library entry's)"
    if pulse.startswith("mm-"):
        from sensing.multimass_library import MULTIMASS

        entry = MULTIMASS[pulse]
        primer = entry.expected
        if belt == "belted" and primer == "must-fire":
            # the belt raises the must-fire speed (16 mph BEV): never lowers it
            primer = expected_class_belted("frontal", entry.bev_kmh)
        return primer, f"{pulse} at {entry.bev_kmh:g} km/h BEV {belt} (the multi-mass model's)"
    from sensing.approximations import parse_name

    name = parse_name(pulse)
    if name.source is None:
        kmh = float(name.speed_kmh)
        basis = f"{pulse} {belt} (a sled pulse: a rigid barrier at {kmh:g} km/h)"
        return by_belt("frontal", kmh), basis
    try:
        _check_generated("source", name.source)
    except MatrixSpecError:
        return None  # not a generated pulse: its own loading says what is wrong with it
    got = _primer_class(name.source, belt, {})
    return None if got is None else (got[0], f"{pulse} by its source {got[1]}")


def _check_class(where: str, expected: str, belt: str, pulse: str, params: dict) -> None:
    """A generated case's class may narrow the primer's (a may-fire case judged either way) but
    not contradict it: a 35 mph barrier called must-not-fire, or an 8 mph one must-fire, made
    a calibration that missed both pass its audit (helper 29); the multi-mass, side, rollover
    and sled pulses were not checked at all (helper 36: a 35 mph multi-mass crash and a side
    MDB at 54 km/h passed as must-not-fire, a side hammer misuse as must-fire)."""
    got = _primer_class(pulse, belt, params)
    if got is None:
        return
    primer, basis = got
    if {expected, primer} == {"must-fire", "must-not-fire"}:
        raise MatrixSpecError(
            f"{where}.expected",
            f"{expected} contradicts the primer's class of {basis} ({primer}: <= 8 mph BEV "
            f"must-not-fire, >= 14 mph must-fire, 16 mph belted, 20 mph for a pole; abuse and "
            f"misuse events must-not-fire); say may-fire to leave it unjudged",
        )


def _beside(path: str, base: Path | None) -> str:
    """A relative path in a spec file is the spec's own directory's (as a config file's paths
    are), not the working directory's: run from elsewhere, a same-named file there would be
    read instead, silently. ``nhtsa:`` names and absolute paths as they are; a spec given as a
    table (``base`` None) keeps the working directory."""
    if base is None or path.startswith("nhtsa:") or Path(path).is_absolute():
        return path
    return str(base / path)


def spec_from_dict(data: dict, source: str = "<spec>", base: Path | None = None) -> MatrixSpec:
    """``base``: the directory relative ``file`` and ``calibration`` paths are in (the spec
    file's; None: the working directory)."""
    if not isinstance(data, dict):
        raise MatrixSpecError(source, "not a table")
    for k in data:
        if k not in ("matrix", "case"):
            raise MatrixSpecError(f"{source}: {k}", "unknown section (known: matrix, case)")
    m = data.get("matrix", {})
    if not isinstance(m, dict):
        raise MatrixSpecError("matrix", "must be a table")
    for k in m:
        if k not in ("name", "calibration", "belt", "margin"):
            raise MatrixSpecError(
                f"matrix.{k}", "unknown key (known: name, calibration, belt, margin)"
            )
    belt = _choice("matrix.belt", m.get("belt", "unbelted"), BELTS)
    margin = _flag("matrix.margin", m.get("margin", False))
    name = _text("matrix.name", m.get("name", "unnamed"))
    calibration = _text(
        "matrix.calibration", m.get("calibration", "default"), '"default" or a calibration path'
    )
    if calibration != "default":
        calibration = _beside(calibration, base)
    raw_cases = data.get("case", [])
    if not isinstance(raw_cases, list) or not raw_cases:
        raise MatrixSpecError(source, "no [[case]] entries")
    cases, skipped, seen = [], [], set()
    for i, raw in enumerate(raw_cases):
        if not isinstance(raw, dict):
            raise MatrixSpecError(f"case {i + 1}", "must be a table")
        c = _case(i, raw, belt, margin, base)
        if c.name in seen:
            raise MatrixSpecError(f"case {i + 1} ({c.name}).name", "duplicate case name")
        seen.add(c.name)
        p = c.file_path()
        if p is not None and not _is_file(p):
            if c.optional:
                skipped.append(f"{c.name}: {p} not found (optional case skipped)")
                continue
            raise MatrixSpecError(f"case {i + 1} ({c.name}).file", f"{p} not found (or not a file)")
        cases.append(c)
    return MatrixSpec(name, calibration, tuple(cases), tuple(skipped))


def _is_file(p: Path) -> bool:
    try:
        return p.is_file()
    except (OSError, ValueError):  # a NUL byte, a name too long, a folder we may not enter
        return False


def load_spec(path: str | Path | None = None) -> MatrixSpec:
    """Load a matrix TOML; ``None`` loads the default matrix shipped in the package."""
    base = None
    if path is None:
        text = resources.files("acu").joinpath("data/default_matrix.toml").read_text()
        source = "default_matrix.toml"
    else:
        base = Path(path).resolve().parent
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise MatrixSpecError(str(path), f"cannot read: {e}") from None
        source = str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise MatrixSpecError(source, f"not valid TOML: {e}") from None
    return spec_from_dict(data, source, base)


# ---- the default matrix -------------------------------------------------------------------------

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


def default_spec_toml(belted: bool = False) -> str:
    """The text of ``acu/data/default_matrix.toml`` (``belted``: ``belted_matrix.toml``; a test
    checks that the shipped files equal it). The same crashes in both: the single-mass library
    with graded speeds, the multi-mass families, loadings and vehicle-to-vehicle crashes, the
    NHTSA tests; classes by ``expected_class`` / ``expected_class_belted`` on the barrier-
    equivalent velocity. Unbelted, every must-fire case needs the margin; belted, those of 30 mph
    BEV and more."""
    import tomli_w

    from sensing.calibrate import BELTED_MARGIN_BEV_KMH, GRADED_SPEEDS_MPH
    from sensing.kinematics import MPH
    from sensing.library import BEV_FACTOR, expected_class, expected_class_belted
    from sensing.multimass_library import MULTIMASS

    rule = expected_class_belted if belted else expected_class
    margin_from = BELTED_MARGIN_BEV_KMH - 0.01 if belted else 0.0
    cases = []

    def add(case: dict, bev_kmh: float | None) -> None:
        if case["expected"] == "must-fire":
            case["margin"] = bev_kmh is not None and bev_kmh >= margin_from
        cases.append(case)

    for e in LIBRARY.values():
        crash = not e.kind.startswith("abuse")
        exp = rule(e.kind, e.speed_kmh) if crash else "must-not-fire"
        add(
            {"name": e.name, "pulse": e.name, "expected": exp},
            e.speed_kmh * BEV_FACTOR[e.kind] if crash else None,
        )
    for kind, speeds in GRADED_SPEEDS_MPH.items():
        base = next(e.name for e in LIBRARY.values() if e.kind == kind)
        for mph in speeds:
            kmh = round(mph * MPH * 3.6, 2)
            add(
                {
                    "name": f"{kind}-{mph}mph",
                    "pulse": base,
                    "params": {"speed_kmh": kmh},
                    "expected": rule(kind, kmh),
                },
                kmh * BEV_FACTOR[kind],
            )
    for e in MULTIMASS.values():
        fit_may = e.kind == "multimass/fit" and e.expected == "may-fire"  # 7292: no ground truth
        add(
            {
                "name": e.name,
                "pulse": e.name,
                "expected": e.expected if fit_may else rule("frontal", e.bev_kmh),
            },
            e.bev_kmh,
        )
    for name, f, exp, _note in NHTSA_CASES:
        add({"name": name, "file": f, "expected": exp, "optional": True}, 57.09)
    # the lateral module's cases, in the default matrix only (the belt changes nothing in
    # them): side crashes held to the margin like the frontal ones; a rollover must fire
    # before the static stability angle
    for e in () if belted else _lateral_entries().values():
        case = {"name": e.name, "pulse": e.name, "expected": e.expected}
        if e.expected == "must-fire":
            case["margin"] = e.name.startswith("side-")
        cases.append(case)
    matrix = {"name": "belted" if belted else "default", "calibration": "default"}
    matrix["belt"] = "belted" if belted else "unbelted"
    return tomli_w.dumps({"matrix": matrix, "case": cases})
