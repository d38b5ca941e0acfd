"""Model parameters fitted to a measurement (docs/fit.md): least squares over parameters by path
(scipy.optimize.least_squares with bounds), on weighted channels over a time window, with
standard errors and 95 % intervals from the Jacobian at the solution.

The parameters file (TOML) says what to fit::

    [fit]
    channels = { "chassis.a" = 0.05, "engine.w" = 5.0 }   # residual scale sigma, SI units
    window = [1.0, 6.0]                                     # model time (s)

    [parameters]
    "driveline.halfshaft.c" = { start = 5.1e3, bounds = [2e3, 1e4] }
    "engagement.mu_pos" = { factor = { start = 1.0, bounds = [0.8, 1.25] } }

Every path and bound is checked against the model before the first simulation; each residual
evaluation is one `Model.simulate(params=...)` of the model loaded once.
"""

from __future__ import annotations

import math
import os
import time
import tomllib
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from drivefeel import _core
from drivefeel.errors import key_lines, line_of, located, nearest
from drivefeel.measured import Measurement, on_grid

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from drivefeel.channelmap import ChannelMap
    from drivefeel.model import Model
    from drivefeel.result import Result

Array = npt.NDArray[np.float64]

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


# The parameters file ---------------------------------------------------------------------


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


# The fit ----------------------------------------------------------------------------------


@dataclass
class _Clock:
    simulate: float = 0.0
    residual: float = 0.0
    simulations: int = 0


class _Problem:
    """The residual vector of the model against the measurement over the window, channel by
    channel divided by sigma; one simulation per evaluation (the last few kept)."""

    def __init__(self, model: Model, data: Measurement, spec: FitSpec) -> None:
        self.model, self.data, self.spec = model, data, spec
        self.scales = np.array([p.scale for p in spec.parameters])
        self.clock = _Clock()
        self.kept: OrderedDict[bytes, Result] = OrderedDict()

    def overrides(self, x: Array) -> dict[str, Any]:
        """The overrides by path for the fitted quantities `x` (unscaled)."""
        return {p.path: p.override(v) for p, v in zip(self.spec.parameters, x, strict=True)}

    def simulate(self, x: Array) -> Result:
        key = np.asarray(x, dtype=np.float64).tobytes()
        if key in self.kept:
            return self.kept[key]
        t0 = time.perf_counter()
        try:
            result = self.model.simulate(params=self.overrides(x))
        except (_core.SimulationError, _core.ModelError) as e:
            # the fit stops here: a made-up residual would mislead the finite differences
            shown = ", ".join(
                f"{p.name} = {v:.6g}" for p, v in zip(self.spec.parameters, x, strict=True)
            )
            what = "simulation" if isinstance(e, _core.SimulationError) else "model"
            raise self.spec.error("parameters", f"the {what} at {shown} failed: {e}") from None
        finally:
            self.clock.simulate += time.perf_counter() - t0
            self.clock.simulations += 1
        self.kept[key] = result
        while len(self.kept) > len(self.scales) + 2:
            self.kept.popitem(last=False)
        return result

    def residuals(self, result: Result) -> Array:
        t0 = time.perf_counter()
        t = self.data.time
        parts = [
            (on_grid(result, name, t) - self.data[name]) / sigma
            for name, sigma in self.spec.channels.items()
        ]
        self.clock.residual += time.perf_counter() - t0
        return np.concatenate(parts)

    def __call__(self, u: Array) -> Array:
        return self.residuals(self.simulate(u * self.scales))


def fit(
    model: Model,
    measurement: Measurement,
    params: str | os.PathLike[str] | Mapping[str, Any] | FitSpec,
    *,
    window: tuple[float, float] | None = None,
    map: ChannelMap | None = None,  # noqa: A002 - as read_measurement's
) -> FitResult:
    """Fit the parameters of `params` (a parameters file, its tables as a mapping, or a
    FitSpec) so that `model` reproduces `measurement` on the channels of `[fit]` over the
    window (the file's `window`, else `window`, else the map's, else the whole measurement).
    With `map` (the measurement's channel map), the measurement is first put on the model's
    time axis by the map's [align] rule, once, against the run at the start values.

    Raises FitError for a bad parameters file, a channel the measurement or the model lacks,
    a window outside the measurement or the run, and a simulation that fails during the fit
    (it stops there: the message names the parameter values and the simulation's error)."""
    import scipy.stats  # noqa: F401 (confidence's; imported before the clock starts)
    from scipy.optimize import least_squares

    t_start = time.perf_counter()
    spec = params if isinstance(params, FitSpec) else read_params(params, model)
    _check_channels(measurement, spec)
    x0 = np.array([p.start for p in spec.parameters])
    probe = _Problem(model, measurement, spec)
    before = probe.simulate(x0)
    if map is not None:
        from drivefeel.measured import align_to_map

        measurement = align_to_map(measurement, before, map)
    default = window or (map.window if map is not None else None)
    data = _windowed(measurement, spec, spec.window or default)
    problem = _Problem(model, data, spec)
    problem.kept, problem.clock = probe.kept, probe.clock
    _check_model(before, data, spec)
    r0 = problem.residuals(before)
    n = len(x0)
    lo = np.array([p.bounds[0] for p in spec.parameters]) / problem.scales
    hi = np.array([p.bounds[1] for p in spec.parameters]) / problem.scales
    max_nfev = None if spec.max_simulations is None else max(1, spec.max_simulations // (n + 1))
    sol = least_squares(
        problem,
        x0 / problem.scales,
        bounds=(lo, hi),
        method=spec.method,
        x_scale=spec.x_scale,
        diff_step=spec.diff_step,
        max_nfev=max_nfev,
    )
    x = sol.x * problem.scales
    after = problem.simulate(x)
    r1 = problem.residuals(after)
    stats = confidence(np.asarray(sol.jac), r1, problem.scales, _slices(data, spec))
    wall = time.perf_counter() - t_start
    return FitResult(
        spec=spec,
        measurement=data,
        start=x0,
        fitted=x,
        overrides=problem.overrides(x),
        before=before,
        after=after,
        residuals_before=r0,
        residuals_after=r1,
        stats=stats,
        simulations=problem.clock.simulations,
        wall_time={
            "total": wall,
            "simulate": problem.clock.simulate,
            "residual": problem.clock.residual,
            "optimizer": wall - problem.clock.simulate - problem.clock.residual,
        },
        status=int(sol.status),
        message=str(sol.message),
        success=bool(sol.success),
        at_bound=[bool(a != 0) for a in sol.active_mask],
    )


def _windowed(m: Measurement, spec: FitSpec, window: tuple[float, float] | None) -> Measurement:
    """The measurement's fitted channels over the window, checked: finite, the window inside
    the measurement."""
    src = m.file or "the measurement"
    t = m.time
    start, stop = window if window is not None else (float(t[0]), float(t[-1]))
    if start < t[0] or stop > t[-1]:
        raise spec.error(
            "fit.window",
            f"the window [{start:g}, {stop:g}] s reaches outside {src}, which covers "
            f"[{t[0]:g}, {t[-1]:g}] s (model time)",
        )
    try:
        part = m.window(start, stop)
    except ValueError as e:
        raise spec.error("fit.window", getattr(e, "message", str(e))) from None
    kept = Measurement(
        part.time, {n: part[n] for n in spec.channels}, part.units, file=m.file, offset=m.offset
    )
    for name in spec.channels:
        if not np.all(np.isfinite(kept[name])):
            raise spec.error(f"fit.channels.{name}", f"{src}: non-finite values in window")
    return kept


def _check_channels(m: Measurement, spec: FitSpec) -> None:
    """Every channel of [fit] is one of the measurement's."""
    for name in spec.channels:
        if name not in m:
            raise spec.error(
                f"fit.channels.{name}",
                f"{m.file or 'the measurement'} has no channel '{name}'"
                f"{nearest(name, m.names[1:])} (it has {', '.join(m.names[1:]) or 'none'})",
            )


def _check_model(result: Result, data: Measurement, spec: FitSpec) -> None:
    """The model has every channel, in the measurement's unit, and its run covers the window."""
    for name in spec.channels:
        if name not in result:
            raise spec.error(
                f"fit.channels.{name}",
                f"the model has no result column '{name}'{nearest(name, result.names[1:])}",
            )
        mu, ru = data.units.get(name, ""), result.unit(name)
        # a signal's column has no unit (""): a logged ratio (% or -, read as "1") fits it
        if mu and mu != ru and not (ru == "" and mu == "1"):
            raise spec.error(
                f"fit.channels.{name}",
                f"the measurement's unit '{mu}' is not the model's '{ru}'",
            )
    t, tm = result["time"], data.time
    if tm[0] < t[0] or tm[-1] > t[-1]:
        raise spec.error(
            "fit.window",
            f"the window [{tm[0]:g}, {tm[-1]:g}] s reaches outside the model's run "
            f"[{t[0]:g}, {t[-1]:g}] s (simulation.stop_time)",
        )


def _slices(data: Measurement, spec: FitSpec) -> list[slice]:
    k = data.time.size
    return [slice(i * k, (i + 1) * k) for i in range(len(spec.channels))]


# Confidence -------------------------------------------------------------------------------


@dataclass
class Confidence:
    """Standard errors, 95 % intervals and correlations of the fitted quantities (unscaled).

    White (independent residuals of one variance): `cov = s^2 (J^T J)^-1` in the scaled
    variables, `s^2 = 2 cost / (m - n)`, mapped back by the scales. Corrected (reported as
    `std_error`, `ci95`): the sandwich `(J^T J)^-1 (sum_c s_c^2 tau_c J_c^T J_c) (J^T J)^-1`
    over the channels c, with each channel's own residual variance s_c^2 and tau_c its
    residuals' integrated autocorrelation time in samples (`_tau`): a channel of m_c points
    counts as m_c / tau_c independent ones, as the variance of a least-squares estimate on
    smooth sensitivities sees stationary correlated noise. Intervals: fitted +- t(0.975,
    dof) std_error, dof = m - n (white), m_eff - n (corrected)."""

    std_error: Array
    ci95: Array  # (n, 2): offsets from the fitted value
    std_error_white: Array
    ci95_white: Array
    correlation: Array
    s2: float
    points: int
    effective_points: float
    tau: list[float]
    rank: int


def confidence(jac: Array, r: Array, scales: Array, channels: Sequence[slice]) -> Confidence:
    """The confidence of the fitted quantities from the Jacobian `jac` (m x n, scaled
    variables) and the residuals `r` at the solution; `channels` slices `r` by channel."""
    from scipy.stats import t as student

    m, n = jac.shape
    s2 = float(r @ r) / max(m - n, 1)
    tau = [_tau(r[s]) for s in channels]
    a = jac.T @ jac
    rank = int(np.linalg.matrix_rank(a))
    a_inv = np.linalg.pinv(a)
    b = np.zeros((n, n))
    for s, k in zip(channels, tau, strict=True):
        jc, rc = jac[s], r[s]
        s2_c = float(rc @ rc) / max(rc.size * (1.0 - n / m), 1.0)
        b += s2_c * k * (jc.T @ jc)
    m_eff = float(sum((s.stop - s.start) / k for s, k in zip(channels, tau, strict=True)))
    found = []
    for cov_u, dof in ((s2 * a_inv, m - n), (a_inv @ b @ a_inv, m_eff - n)):
        cov = cov_u * np.outer(scales, scales)
        se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        if rank < n:
            se[:] = np.nan
        q = float(student.ppf(0.975, max(dof, 1.0)))
        found.append((cov, se, np.column_stack([-q * se, q * se])))
    (_, se_w, ci_w), (cov, se, ci) = found
    sd = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    return Confidence(se, ci, se_w, ci_w, corr, s2, m, m_eff, tau, rank)


def _tau(r: Array, c: float = 5.0) -> float:
    """Integrated autocorrelation time (samples) of one channel's residuals: 1 + 2 sum of
    the autocorrelations rho_k for k <= K, K the first lag with K >= c tau(K) (Sokal's
    window); at least 1 (white noise gives 1: no correction below independence)."""
    d = r - r.mean()
    k = d.size
    if k < 4 or not np.any(d):
        return 1.0
    f = np.fft.rfft(d, n=2 * k)
    acf = np.fft.irfft(f * np.conj(f))[:k]
    rho = acf / acf[0]
    taus = 2.0 * np.cumsum(rho) - 1.0
    lags = np.arange(k)
    stop = np.nonzero(lags >= c * taus)[0]
    tau = float(taus[stop[0]] if stop.size else taus[-1])
    return max(tau, 1.0)


# The result -------------------------------------------------------------------------------


@dataclass
class FitResult:
    """What `fit` found: start and fitted values (a factor's value is the factor), their
    confidence, the overrides to apply (`overrides`: a factor as its scaled table), the runs
    before and after, residuals, simulations and times, scipy's status."""

    spec: FitSpec
    measurement: Measurement
    start: Array
    fitted: Array
    overrides: dict[str, Any]
    before: Result
    after: Result
    residuals_before: Array
    residuals_after: Array
    stats: Confidence
    simulations: int
    wall_time: dict[str, float]
    status: int
    message: str
    success: bool
    at_bound: list[bool] = field(default_factory=list)

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.spec.parameters]

    def interval(self, i: int, white: bool = False) -> tuple[float, float]:
        """The 95 % interval of quantity `i` (autocorrelation-corrected unless `white`)."""
        ci = self.stats.ci95_white if white else self.stats.ci95
        return float(self.fitted[i] + ci[i, 0]), float(self.fitted[i] + ci[i, 1])

    def channel_rms(self, residuals: Array) -> dict[str, float]:
        """RMS of model - measured per channel, in the channel's SI unit."""
        k = self.measurement.time.size
        return {
            name: float(np.sqrt(np.mean((residuals[i * k : (i + 1) * k] * sigma) ** 2)))
            for i, (name, sigma) in enumerate(self.spec.channels.items())
        }

    def to_dict(self) -> dict[str, Any]:
        """The content of fit.json (docs/fit.md)."""
        st = self.stats
        rms0, rms1 = self.channel_rms(self.residuals_before), self.channel_rms(self.residuals_after)
        t = self.measurement.time
        return {
            "parameters": [
                {
                    "path": p.path,
                    "kind": "factor" if p.factor else "value",
                    "column": p.column,
                    "bounds": list(p.bounds),
                    "start": float(self.start[i]),
                    "fitted": float(self.fitted[i]),
                    "std_error": float(st.std_error[i]),
                    "ci95": list(self.interval(i)),
                    "std_error_white": float(st.std_error_white[i]),
                    "ci95_white": list(self.interval(i, white=True)),
                    "at_bound": self.at_bound[i] if self.at_bound else False,
                }
                for i, p in enumerate(self.spec.parameters)
            ],
            "correlation": st.correlation.tolist(),
            "channels": {
                name: {
                    "sigma": sigma,
                    "unit": self.measurement.units.get(name, ""),
                    "rms_before": rms0[name],
                    "rms_after": rms1[name],
                    "tau": st.tau[i],
                }
                for i, (name, sigma) in enumerate(self.spec.channels.items())
            },
            "window": [float(t[0]), float(t[-1])],
            "points": st.points,
            "effective_points": st.effective_points,
            "s2": st.s2,
            "cost_before": 0.5 * float(self.residuals_before @ self.residuals_before),
            "cost_after": 0.5 * float(self.residuals_after @ self.residuals_after),
            "simulations": self.simulations,
            "wall_time_s": self.wall_time,
            "status": self.status,
            "message": self.message,
            "success": self.success,
            "jacobian_rank": st.rank,
            "overrides": self.overrides,
            "params_file": self.spec.source,
            "measurement": self.measurement.file,
        }

    def to_toml(self, header: Sequence[str] = ()) -> str:
        """fitted.toml: one `"path" = value` line per fitted override (docs/fit.md), which
        `drivefeel run -s @FILE` and `drivefeel.load(path, params=FILE)` take."""
        lines = [f"# {h}" for h in header]
        for p, x, (path, value) in zip(
            self.spec.parameters, self.fitted, self.overrides.items(), strict=True
        ):
            note = f"  # factor {x:.6g} on {toml_value(p.base)}" if p.factor else ""
            lines.append(f'"{path}" = {toml_value(value)}{note}')
        return "\n".join(lines) + "\n"

    def summary(self) -> str:
        """The printed table: parameters, channels, cost, simulations, scipy's message."""
        rows = [("parameter", "start", "fitted", "std error", "95 % interval")]
        for i, name in enumerate(self.names):
            lo, hi = self.interval(i)
            rows.append(
                (
                    name + (" [at bound]" if self.at_bound and self.at_bound[i] else ""),
                    f"{self.start[i]:.6g}",
                    f"{self.fitted[i]:.6g}",
                    f"{self.stats.std_error[i]:.3g}",
                    f"[{lo:.6g}, {hi:.6g}]",
                )
            )
        rms0, rms1 = self.channel_rms(self.residuals_before), self.channel_rms(self.residuals_after)
        rows.append(("channel", "sigma", "rms before", "rms after", "unit"))
        for name, sigma in self.spec.channels.items():
            unit = self.measurement.units.get(name, "") or "-"
            rows.append((name, f"{sigma:g}", f"{rms0[name]:.4g}", f"{rms1[name]:.4g}", unit))
        widths = [max(len(r[j]) for r in rows) for j in range(5)]
        text = [
            "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows
        ]
        d = self.to_dict()
        text.append(
            f"cost {d['cost_before']:.6g} -> {d['cost_after']:.6g}; {self.simulations} "
            f"simulations in {self.wall_time['total']:.2f} s; {self.message}"
        )
        if len(self.names) > 1:
            c = self.stats.correlation
            pairs = [
                f"{self.names[i]} ~ {self.names[j]}: {c[i, j]:+.3f}"
                for i in range(len(self.names))
                for j in range(i + 1, len(self.names))
            ]
            text.append("correlation: " + "; ".join(pairs))
        return "\n".join(text)

    def plot(self, path: str | os.PathLike[str] | None = None) -> Figure:
        """The overlay: per fitted channel the measurement with the model before and after,
        and below it the residual model - measured before and after."""
        from drivefeel.experiment import _figure, _finish

        names = list(self.spec.channels)
        fig, ax = _figure(2 * len(names), 3.2 * len(names) + 0.8)
        t = self.measurement.time
        labels = []
        for k, name in enumerate(names):
            top, low = ax[2 * k], ax[2 * k + 1]
            y = self.measurement[name]
            top.plot(t, y, ".", ms=1.5, color="0.55", label="measured")
            for label, r, style in (("before", self.before, "--"), ("fitted", self.after, "-")):
                model = on_grid(r, name, t)
                top.plot(t, model, style, linewidth=1.0, label=f"model {label}")
                low.plot(t, model - y, style, linewidth=0.6, label=f"{label}")
            unit = self.measurement.units.get(name, "") or "-"
            labels += [f"{name} [{unit}]", f"model - measured [{unit}]"]
        return _finish(fig, ax, labels, path, "drivefeel fit: measured, model before and after")


def toml_value(v: Any) -> str:
    """A number, list or table as TOML text (floats by repr: they read back to the bit)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return ("-inf" if v < 0 else "inf") if math.isinf(v) else "nan"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    return "[" + ", ".join(toml_value(x) for x in v) + "]"
