"""Text from a spec or calibration (case names, calibration and matrix names, notes) as
Markdown that cannot change the report's structure.

A case named ``f8 | frontal | ... | pass |`` added cells to its table row, and a calibration
named with newlines wrote its own ``# Matrix ...: PASS`` heading into the report (helper 36):
what a user wrote stays one cell, one line. JSON and standard output are not Markdown and keep
the text as it is.
"""

from __future__ import annotations

import re

# every C0 and C1 control character and the Unicode line and paragraph separators: any of them
# can end a line (or a table row) in one renderer or another
_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029]")


def _visible(text: str) -> str:
    """Control characters as their Python escapes (``\\n``), so they are seen, not obeyed."""
    return _CONTROL.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), text)


def md_cell(value) -> str:
    """``value`` as the text of one Markdown table cell: one line, its ``|`` escaped (GFM reads
    ``\\|`` as a pipe inside a cell), and its backslashes first, so a name ending in one cannot
    turn the escape of the next pipe into an escaped backslash and a cell boundary."""
    return _visible(str(value)).replace("\\", "\\\\").replace("|", "\\|")


def md_code(value) -> str:
    """``value`` as one inline code span, on one line: fenced by more backticks than the
    longest run inside it (CommonMark), so a backtick in the name cannot end the span."""
    text = _visible(str(value))
    runs = [len(r) for r in re.findall("`+", text)]
    fence = "`" * (max(runs, default=0) + 1)
    pad = " " if text.startswith("`") or text.endswith("`") else ""
    return f"{fence}{pad}{text}{pad}{fence}"


def md_row(*cells) -> str:
    """One Markdown table row, every cell through ``md_cell``."""
    return "| " + " | ".join(md_cell(c) for c in cells) + " |"


__all__ = ["md_cell", "md_code", "md_row"]
