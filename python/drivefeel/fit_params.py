"""The parameters file of `drivefeel fit` (docs/fit.md, "The parameters file"): what to fit,
read and checked against the model before the first simulation.

    [fit]
    channels = { "chassis.a" = 0.05, "engine.w" = 0.5 }   # residual scale sigma, SI units
    window = [1.0, 9.0]                                     # model time (s)

    [parameters]
    "driveline.halfshaft.c" = { start = 5.1e3, bounds = [2e3, 1e4] }
    "engagement.mu_pos" = { factor = { start = 1.0, bounds = [0.8, 1.25] } }

Every path must exist and hold a number (or, for a factor, a table, list or number), every
start lie within its bounds; errors are `FitError`, one line naming the file, line and key.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from drivefeel import _core
from drivefeel.errors import key_lines, line_of, located, nearest

if TYPE_CHECKING:
    from drivefeel.model import Model

FIT_KEYS = ("channels", "window", "max_simulations", "method", "x_scale", "diff_step")
PARAM_KEYS = ("start", "bounds", "factor", "column")
FACTOR_KEYS = ("start", "bounds")
METHODS = ("trf", "dogbox")
#: Relative finite-difference step of the Jacobian (in the scaled variables): far above the
#: simulation's own noise (its tolerances are ~1e-6), far below the parameters' scale.
DIFF_STEP = 1e-3


class FitError(_core.ModelError):
    """A parameters file, channel or window the fit cannot use, or a failed simulation inside
    the fit; one line: `FILE[:LINE]: fit error (key 'KEY'): MESSAGE`."""


def error(source: str, key: str, message: str, line: int | None = None) -> FitError:
    """A FitError shaped like every other drivefeel error."""
    return located(FitError, "fit", message, source, line, key)


@dataclass(frozen=True)
class FitParam:
    """One fitted quantity: the value at `path` (`factor` False), or a factor on it (a table's
    column `column`, every entry of a list, or a number): `base` is the model's value then."""

    path: str
    start: float
    bounds: tuple[float, float]
    factor: bool = False
    base: Any = None
    column: int | None = None

    @property
    def name(self) -> str:
        """The label of reports: the path, with ` (factor)` for a factor."""
        return f"{self.path} (factor)" if self.factor else self.path

    @property
    def scale(self) -> float:
        """The optimizer works on value / scale (about 1): the start value, else the width."""
        if self.start != 0.0:
            return abs(self.start)
        lo, hi = self.bounds
        return hi - lo if math.isfinite(hi - lo) else 1.0

    def override(self, x: float) -> Any:
        """The value the override at `path` takes for the fitted quantity `x`."""
        if not self.factor:
            return float(x)
        return _scaled(self.base, float(x), self.column)


@dataclass(frozen=True)
class FitSpec:
    """A checked parameters file: channels with their sigma (SI), window (None: the whole
    overlap of measurement and run), the parameters and the optimizer's settings."""

    channels: dict[str, float]
    parameters: list[FitParam]
    window: tuple[float, float] | None = None
    max_simulations: int | None = None
    method: str = "trf"
    x_scale: float | list[float] | str = 1.0
    diff_step: float = DIFF_STEP
    source: str = "params"
    #: {key: line} of the file (`errors.key_lines`), for the line of an error
    lines: Mapping[str, int] = field(default_factory=dict, repr=False)

    def error(self, key: str, message: str) -> FitError:
        """A FitError at `key` of the parameters file (with its line when known)."""
        return error(self.source, key, message, line_of(self.lines, key))


def read_params(source: str | os.PathLike[str] | Mapping[str, Any], model: Model) -> FitSpec:
    """The parameters file (a path, or its tables as a mapping), checked against `model`:
    every path exists and holds a number (or, for a factor, a table, list or number), every
    start lies within its bounds, lo < hi; channels have sigma > 0. No simulation runs."""
    if isinstance(source, Mapping):
        return _spec(source, model, "params", {})
    path = Path(source)
    try:
        text = path.read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except OSError as e:
        raise error(str(path), "", f"cannot read the parameters file: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise error(str(path), "", f"not valid TOML: {e}") from None
    return _spec(data, model, str(path), key_lines(text))


def _spec(data: Mapping[str, Any], model: Model, source: str, lines: Mapping[str, int]) -> FitSpec:
    def fail(key: str, message: str) -> FitError:
        return error(source, key, message, line_of(lines, key))

    for k in data:
        if k not in ("fit", "parameters"):
            raise fail(k, f"unknown table [{k}]{nearest(k, ['fit', 'parameters'])}")
    fit = data.get("fit", {})
    if not isinstance(fit, Mapping):
        raise fail("fit", "must be a table")
    for k in fit:
        if k not in FIT_KEYS:
            raise fail(f"fit.{k}", f"unknown key{nearest(k, FIT_KEYS)}")
    params = data.get("parameters")
    if not isinstance(params, Mapping) or not params:
        raise fail("parameters", "the file names no parameter: add [parameters]")
    values = {p.path: p.value for p in model.params()}
    return FitSpec(
        channels=_channels(fit.get("channels"), fail),
        parameters=[_param(path, v, values, fail) for path, v in params.items()],
        window=_window(fit.get("window"), fail),
        max_simulations=_max_simulations(fit.get("max_simulations"), fail),
        method=_method(fit.get("method", "trf"), fail),
        x_scale=_x_scale(fit.get("x_scale", 1.0), len(params), fail),
        diff_step=_positive(fit.get("diff_step", DIFF_STEP), "fit.diff_step", fail),
        source=source,
        lines=lines,
    )


Fail = Callable[[str, str], FitError]


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _channels(v: Any, fail: Fail) -> dict[str, float]:
    if not isinstance(v, Mapping) or not v:
        raise fail("fit.channels", 'needs channels = { "chassis.a" = SIGMA, ... } (SI units)')
    out = {}
    for name, sigma in v.items():
        out[str(name)] = _positive(sigma, f"fit.channels.{name}", fail)
    return out


def _positive(v: Any, key: str, fail: Fail) -> float:
    if not _is_number(v) or not math.isfinite(v) or v <= 0:
        raise fail(key, f"must be a number > 0, found {v!r}")
    return float(v)


def _window(v: Any, fail: Fail) -> tuple[float, float] | None:
    if v is None:
        return None
    if not isinstance(v, list | tuple) or len(v) != 2 or not all(map(_is_number, v)):
        raise fail("fit.window", f"must be [start, stop] in s, found {v!r}")
    if not v[0] < v[1]:
        raise fail("fit.window", f"needs start < stop, found [{v[0]:g}, {v[1]:g}]")
    return float(v[0]), float(v[1])


def _max_simulations(v: Any, fail: Fail) -> int | None:
    if v is None:
        return None
    if not isinstance(v, int) or isinstance(v, bool) or v < 1:
        raise fail("fit.max_simulations", f"must be an integer >= 1, found {v!r}")
    return v


def _method(v: Any, fail: Fail) -> str:
    if v not in METHODS:
        raise fail("fit.method", f"must be one of {', '.join(METHODS)}, found {v!r}")
    return str(v)


def _x_scale(v: Any, n: int, fail: Fail) -> float | list[float] | str:
    if v == "jac":
        return "jac"
    if _is_number(v) and v > 0:
        return float(v)
    if isinstance(v, list) and len(v) == n and all(_is_number(x) and x > 0 for x in v):
        return [float(x) for x in v]
    raise fail("fit.x_scale", f'must be "jac", a number > 0 or {n} of them, found {v!r}')


def _param(path: Any, v: Any, values: Mapping[str, Any], fail: Fail) -> FitParam:
    """One `[parameters]` entry, checked against the model's value at the path."""
    key = f"parameters.{path}"
    if path not in values:
        close = nearest(str(path), list(values), n=3, cutoff=0.6)
        raise fail(key, f"the model has no path '{path}'{close}")
    if not isinstance(v, Mapping):
        raise fail(key, "must be a table: { start = X, bounds = [LO, HI] } or { factor = ... }")
    for k in v:
        if k not in PARAM_KEYS:
            raise fail(f"{key}.{k}", f"unknown key{nearest(k, PARAM_KEYS)}")
    value = values[path]
    if "factor" in v:
        if "start" in v or "bounds" in v:
            raise fail(key, "give either start and bounds or factor = { start, bounds }")
        f = v["factor"]
        if not isinstance(f, Mapping):
            raise fail(f"{key}.factor", "must be a table { start = 1.0, bounds = [LO, HI] }")
        for k in f:
            if k not in FACTOR_KEYS:
                raise fail(f"{key}.factor.{k}", f"unknown key{nearest(k, FACTOR_KEYS)}")
        column = _column(value, v.get("column"), key, fail)
        start, bounds = _start_bounds(f, 1.0, f"{key}.factor", fail)
        return FitParam(str(path), start, bounds, True, value, column)
    if "column" in v:
        raise fail(f"{key}.column", "column goes with factor = { ... }")
    if not _is_number(value):
        raise fail(key, f"the model's value is {value!r}, not a number: fit a factor on it")
    start, bounds = _start_bounds(v, float(value), key, fail)
    return FitParam(str(path), start, bounds)


def _column(value: Any, column: Any, key: str, fail: Fail) -> int | None:
    """The column a factor scales: a table's value column (the last of two, else `column`);
    None for a list of numbers or a number (every entry is scaled)."""
    if _is_number(value):
        if column is not None:
            raise fail(f"{key}.column", "the model's value is a number: it has no columns")
        return None
    if not isinstance(value, list) or not value:
        raise fail(key, f"the model's value is {value!r}: a factor needs numbers")
    if all(_is_number(x) for x in value):
        if column is not None:
            raise fail(f"{key}.column", "the model's value is a list: it has no columns")
        return None
    widths = {len(r) if isinstance(r, list) else -1 for r in value}
    if len(widths) != 1 or min(widths) < 1 or not all(_is_number(x) for r in value for x in r):
        raise fail(key, "a factor needs a table of numbers (rows of equal length)")
    width = widths.pop()
    if column is None:
        if width != 2:
            raise fail(f"{key}.column", f"a table of {width} columns: say which (column = N)")
        return 1
    if not isinstance(column, int) or isinstance(column, bool) or not 0 <= column < width:
        raise fail(f"{key}.column", f"must be 0 to {width - 1} (0-based), found {column!r}")
    return column


def _start_bounds(
    v: Mapping[str, Any], default: float, key: str, fail: Fail
) -> tuple[float, tuple[float, float]]:
    start = v.get("start", default)
    if not _is_number(start) or not math.isfinite(start):
        raise fail(f"{key}.start", f"must be a finite number, found {start!r}")
    b = v.get("bounds")
    if not isinstance(b, list) or len(b) != 2 or not all(map(_is_number, b)):
        raise fail(f"{key}.bounds", f"needs bounds = [LO, HI] (numbers), found {b!r}")
    lo, hi = float(b[0]), float(b[1])
    if not lo < hi:
        raise fail(f"{key}.bounds", f"needs LO < HI, found [{lo:g}, {hi:g}]")
    if not lo <= start <= hi:
        raise fail(f"{key}.bounds", f"[{lo:g}, {hi:g}] excludes the start value {start:g}")
    return float(start), (lo, hi)


def _scaled(base: Any, x: float, column: int | None) -> Any:
    if _is_number(base):
        return base * x
    if column is None:
        return [float(b) * x for b in base]
    return [[float(c) * x if j == column else c for j, c in enumerate(r)] for r in base]
