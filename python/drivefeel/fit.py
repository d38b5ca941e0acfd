"""Model parameters fitted to a measurement (docs/fit.md): least squares over parameters by path
(scipy.optimize.least_squares with bounds), on weighted channels over a time window, with
standard errors and 95 % intervals from the Jacobian at the solution.

`fit` runs it: the residual vector, (model - measured) / sigma per channel at the measured
times of the window, costs one `Model.simulate(params=...)` of the model loaded once. The
parameters file and its checks: `drivefeel.fit_params`; the confidence:
`drivefeel.fit_confidence`; what is reported and written: `drivefeel.fit_result`.
"""

from __future__ import annotations

import os
import time
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from drivefeel import _core
from drivefeel.errors import nearest
from drivefeel.fit_confidence import Confidence, confidence
from drivefeel.fit_params import FitError, FitParam, FitSpec, read_params
from drivefeel.fit_result import FitResult, toml_value
from drivefeel.measured import Measurement, on_grid

if TYPE_CHECKING:
    from drivefeel.channelmap import ChannelMap
    from drivefeel.model import Model
    from drivefeel.result import Result

__all__ = [
    "Confidence",
    "FitError",
    "FitParam",
    "FitResult",
    "FitSpec",
    "confidence",
    "fit",
    "read_params",
    "toml_value",
]

Array = npt.NDArray[np.float64]


@dataclass
class _Clock:
    """Where a fit's time goes: simulations (their count and seconds), residual building."""

    simulate: float = 0.0
    residual: float = 0.0
    simulations: int = 0

    def split(self, total: float) -> dict[str, float]:
        """fit.json's wall_time_s: total, simulate, residual and the optimizer (the rest)."""
        rest = total - self.simulate - self.residual
        return {
            "total": total,
            "simulate": self.simulate,
            "residual": self.residual,
            "optimizer": rest,
        }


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
    import scipy.optimize  # noqa: F401 - imported before the clock starts, as
    import scipy.stats  # noqa: F401 - is the confidence's t quantile

    t_start = time.perf_counter()
    spec = params if isinstance(params, FitSpec) else read_params(params, model)
    _check_channels(measurement, spec)
    x0 = np.array([p.start for p in spec.parameters])
    problem, before = _problem(model, measurement, spec, x0, window, map)
    sol = _least_squares(problem, x0)
    x = sol.x * problem.scales
    after = problem.simulate(x)
    r1 = problem.residuals(after)
    stats = confidence(np.asarray(sol.jac), r1, problem.scales, _slices(problem.data, spec))
    return FitResult(
        spec=spec,
        measurement=problem.data,
        start=x0,
        fitted=x,
        overrides=problem.overrides(x),
        before=before,
        after=after,
        residuals_before=problem.residuals(before),
        residuals_after=r1,
        stats=stats,
        simulations=problem.clock.simulations,
        wall_time=problem.clock.split(time.perf_counter() - t_start),
        status=int(sol.status),
        message=str(sol.message),
        success=bool(sol.success),
        at_bound=[bool(a != 0) for a in sol.active_mask],
    )


def _problem(
    model: Model,
    measurement: Measurement,
    spec: FitSpec,
    x0: Array,
    window: tuple[float, float] | None,
    channel_map: ChannelMap | None,
) -> tuple[_Problem, Result]:
    """The problem on the window of the measurement put on the model's time axis, and the
    run at the start values `x0` (against which the map's [align] rule aligns, once)."""
    probe = _Problem(model, measurement, spec)
    before = probe.simulate(x0)
    if channel_map is not None:
        from drivefeel.measured import align_to_map

        measurement = align_to_map(measurement, before, channel_map)
    default = window or (channel_map.window if channel_map is not None else None)
    data = _windowed(measurement, spec, spec.window or default)
    problem = _Problem(model, data, spec)
    problem.kept, problem.clock = probe.kept, probe.clock  # the start run counts, once
    _check_model(before, data, spec)
    return problem, before


def _least_squares(problem: _Problem, x0: Array) -> Any:
    """scipy's bounded least squares on the scaled variables u = x / scale (about 1)."""
    from scipy.optimize import least_squares

    spec = problem.spec
    lo = np.array([p.bounds[0] for p in spec.parameters]) / problem.scales
    hi = np.array([p.bounds[1] for p in spec.parameters]) / problem.scales
    # an iteration costs one simulation and n more for the forward-difference Jacobian
    n = len(x0)
    max_nfev = None if spec.max_simulations is None else max(1, spec.max_simulations // (n + 1))
    return least_squares(
        problem,
        x0 / problem.scales,
        bounds=(lo, hi),
        method=spec.method,
        x_scale=spec.x_scale,
        diff_step=spec.diff_step,
        max_nfev=max_nfev,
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
