"""One-line errors of the Python layer, shaped like the core's: `FILE:LINE: KIND error (key
'KEY'): MESSAGE`, with the attributes `file`, `line`, `key`, `kind` and `message` that
`drivefeel.ModelError` carries; the line of a key in a TOML text (for the files that Python
reads itself: channel maps, fit parameters files, overrides files); and the "did you mean"
hint of an unknown name. The core's model loader points at lines of its own (spec.rs).
"""

from __future__ import annotations

import difflib
import os
import re
from collections.abc import Mapping, Sequence
from typing import TypeVar

from drivefeel._core import ModelError

E = TypeVar("E", bound=ModelError)


def located(
    cls: type[E],
    kind: str,
    message: str,
    file: str | os.PathLike[str] | None = None,
    line: int | None = None,
    key: str | None = None,
) -> E:
    """`cls` ('FILE:LINE: KIND error (key 'KEY'): MESSAGE', each part only when known) with
    the attributes of a core error, so that every drivefeel error reads and inspects alike."""
    where = "" if file is None else f"{file}:{line}: " if line is not None else f"{file}: "
    what = f" (key '{key}')" if key else ""
    err = cls(f"{where}{kind} error{what}: {message}")
    err.file = None if file is None else os.fspath(file)  # type: ignore[attr-defined]
    err.line, err.key, err.message = line, key, message  # type: ignore[attr-defined]
    err.kind = kind.split()[0]  # type: ignore[attr-defined]
    return err


def nearest(word: str, choices: Sequence[str], n: int = 1, cutoff: float = 0.5) -> str:
    """ "; did you mean 'x'?" (up to `n` names, closest first) for the closest choices, or
    nothing (difflib's ratio at least `cutoff`)."""
    close = difflib.get_close_matches(word, list(choices), n=n, cutoff=cutoff)
    return f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""


# A table header: `[name]`, `[a.b]`, `["quoted.name"]`; not the row of an array that spans
# lines (`  [20.0, 0.13],`: no blanks or commas in a header).
_HEADER = re.compile(r"""^\s*\[\s*((?:"[^"]*"|'[^']*'|[A-Za-z0-9_.-])+?)\s*\]\s*(#.*)?$""")
# A key at the start of a line: bare (dotted) or quoted.
_KEY = re.compile(r"""^\s*("(?:[^"\\]|\\.)*"|'[^']*'|[A-Za-z0-9_.-]+)\s*=""")


def key_lines(text: str) -> dict[str, int]:
    """{'table.key': line} of every table header and `key = ...` line of a TOML text (the
    first one of each), quoted keys unquoted: `[parameters]` then `"a.b" = ...` gives
    'parameters.a.b'. Good enough to point an error at a line (`line_of`)."""
    out: dict[str, int] = {}
    table = ""
    for i, raw in enumerate(text.splitlines(), 1):
        if h := _HEADER.match(raw):
            table = _unquote(h.group(1))
            out.setdefault(table, i)
        elif k := _KEY.match(raw):
            key = _unquote(k.group(1))
            out.setdefault(f"{table}.{key}" if table else key, i)
    return out


def _unquote(key: str) -> str:
    """A TOML key as a dotted path: quotes dropped, blanks around the dots removed."""
    return re.sub(r"\s*\.\s*", ".", key.replace('"', "").replace("'", "").strip())


def line_of(lines: Mapping[str, int], key: str) -> int | None:
    """The line of `key` in `key_lines`: its own, else that of its longest dotted prefix (a
    key inside an inline table: 'fit.channels.chassis.a' is on the line of 'fit.channels'),
    else the first key below it (a bare dotted key `a.b = 1` read as the table 'a')."""
    parts = key.split(".")
    for k in range(len(parts), 0, -1):
        hit = lines.get(".".join(parts[:k]))
        if hit is not None:
            return hit
    below = [n for k2, n in lines.items() if k2.startswith(key + ".")]
    return min(below) if below else None
