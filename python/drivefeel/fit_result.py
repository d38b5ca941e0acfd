"""What `drivefeel fit` found and writes (docs/fit.md, "Outputs"): `FitResult` with fit.json
(`to_dict`), fitted.toml (`to_toml`, read back by `drivefeel run -s @FILE` and
`load(params=FILE)`), the printed table (`summary`) and overlay.png (`plot`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from drivefeel.fit_confidence import Confidence
from drivefeel.fit_params import FitSpec
from drivefeel.measured import Measurement, on_grid

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from drivefeel.result import Result

Array = npt.NDArray[np.float64]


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
