"""The filter a file says a channel was already given: its CFC, or that it is unknown.

A channel a test lab exported filtered (an ISO-MME code ending ``D``, a CSV header
``Accel X (m/s^2) CFC60``) must not be filtered again: CFC60 run twice is no CFC60 (10146's
45.4 g peak read 43.8). Where the file states it, the analysis leaves such a channel as it is
(``sensing.conditioning.condition``) and says so; a band narrower than the one asked cannot be
restored, and that is said too.

Sources, per channel:

* an ISO/TS 13499 channel code's 16th character (RED B 1.6.2, "Filter Class", as transcribed
  in jonaskeller14/pyisomme, pyisomme/channel_codes.xml): ``0`` unfiltered, ``A``/``E`` CFC1000,
  ``B``/``F`` CFC600, ``C``/``G`` CFC180, ``D``/``H`` CFC60 (the two letters: the J211:MAR95 and
  the OCT88 editions), ``L`` CFC20, ``1`` NHTSA's FIR 100 (a 100 Hz band: CFC60's), ``P``
  prefiltered above CFC1000 (raw for every class this tool applies), ``Q`` prefiltered below
  CFC60, ``S`` a special filter the header describes, ``2``/``3`` combined classes (dummy
  criteria);
* an ISO-MME channel header's ``Channel frequency class`` (a number; ``NOVALUE``: none);
* a ``CFC`` word with its class in a channel's name (CSV header, MDF4 or TDMS name):
  ``cfc60``, ``CFC 180``, ``accel_x_cfc_60``.

Two sources that disagree are an error: which one is the data's cannot be known.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass


@dataclass(frozen=True)
class StatedFilter:
    """``cfc``: the class the data's band is (``math.inf``: unfiltered, wider than any class;
    None: its band is unknown); ``what``: the filter in words; ``source``: where the file
    says it (for the notes)."""

    cfc: float | None
    what: str
    source: str

    @property
    def text(self) -> str:
        return f"{self.what} ({self.source})"


# ISO/TS 13499 filter class character -> (CFC, description)
_ISO_FILTER: dict[str, tuple[float | None, str]] = {
    "0": (math.inf, "unfiltered"),
    # prefiltered above CFC1000: every class applied here is narrower, so it is raw data here
    "P": (math.inf, "prefiltered above CFC1000"),
    "A": (1000.0, "CFC1000"),
    "E": (1000.0, "CFC1000 (J211:OCT88)"),
    "B": (600.0, "CFC600"),
    "F": (600.0, "CFC600 (J211:OCT88)"),
    "C": (180.0, "CFC180"),
    "G": (180.0, "CFC180 (J211:OCT88)"),
    "D": (60.0, "CFC60"),
    "H": (60.0, "CFC60 (J211:OCT88)"),
    "L": (20.0, "CFC20"),
    "1": (60.0, "NHTSA FIR 100 (a 100 Hz band, CFC60's)"),
    "Q": (60.0, "prefiltered below CFC60"),
    "S": (None, "a special filter (described in the channel header)"),
    "2": (None, "a combined filter class (2)"),
    "3": (None, "a combined filter class (3)"),
}
# a 16-character ISO/TS 13499 code of a quantity the importers read (an acceleration, an
# angular velocity, a pressure) as a word of a name or a channel code field
_ISO_CODE16 = re.compile(
    r"(?<![0-9A-Z?])[0-9A-Z?]{12}(?:AC|AV|PR)[0-9A-Z?]([0-9A-Z?])(?![0-9A-Z?])"
)
# a CFC word and its class: "cfc60", "CFC 180", "cfc_60", "CFC-1000"
_CFC_WORD = re.compile(r"(?<![a-z0-9])cfc[\s_\-]*(\d{1,4}(?:\.\d+)?)(?![0-9])", re.IGNORECASE)


def from_iso_code(code: str) -> StatedFilter | None:
    """The filter a 16-character ISO/TS 13499 code states (None: no such code, or a character
    that states no band: "V" video, "X" constant, "?" unknown)."""
    m = _ISO_CODE16.search((code or "").upper())
    if m is None:
        return None
    c = m.group(1)
    entry = _ISO_FILTER.get(c)
    if entry is None:
        return None
    cfc, what = entry
    return StatedFilter(cfc, what, f"the code's filter class {c!r}")


def from_name(name: str) -> StatedFilter | None:
    """A CFC word in a channel's name (CSV header, MDF4 or TDMS name), else its ISO code's."""
    classes = {float(m.group(1)) for m in _CFC_WORD.finditer(name or "")}
    if len(classes) > 1:
        return StatedFilter(None, "several CFC classes", f"its name {name!r}")
    if classes:
        cfc = classes.pop()
        if cfc > 0:
            return StatedFilter(cfc, f"CFC{cfc:g}", f"its name {name!r}")
        return StatedFilter(None, f"CFC{cfc:g}", f"its name {name!r}")
    return from_iso_code(name)


_FIELD = "the channel header's 'Channel frequency class'"


def from_mme_field(value: str | None) -> StatedFilter | None:
    """An ISO-MME header's ``Channel frequency class`` (a number; NOVALUE or empty: none)."""
    v = (value or "").strip()
    if not v or v.upper() == "NOVALUE":
        return None
    try:
        cfc = float(v)
    except ValueError:
        return StatedFilter(None, f"a channel frequency class {v!r}", _FIELD)
    if cfc == 0:
        return StatedFilter(math.inf, "unfiltered (class 0)", _FIELD)
    if not cfc > 0:
        return StatedFilter(None, f"a channel frequency class {v!r}", _FIELD)
    return StatedFilter(cfc, f"CFC{cfc:g}", _FIELD)


def one_statement(*stated: StatedFilter | None) -> StatedFilter | None | str:
    """The sources' one statement; a str (the reason) when two disagree."""
    said = [s for s in stated if s is not None]
    if not said:
        return None
    if len({s.cfc for s in said}) > 1:
        return " and ".join(s.text for s in said)
    return said[0]
