"""A simulated launch beside a measured one: the overlay figure, the driveability metrics of
both with the same filters, their differences, and the error per channel
(`drivefeel compare MODEL.toml --measured LOG --map MAP.toml`; docs/measured-data.md).

Same filters means one `MetricsConfig` for both runs, the same input columns (`same_columns`),
and one uniform metrics grid: when the
experiment's [metrics] table leaves `sample_rate` unset, both are evaluated at the
measurement's grid rate (the model's output interval would otherwise give the model a coarser
grid and, for the VDV, a different W_d band limit than the measurement).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from drivefeel import experiment, metrics
from drivefeel.channelmap import ChannelMap, as_map
from drivefeel.measured import Measurement, align_to_map, errors, read_measurement, score_window

if TYPE_CHECKING:
    from matplotlib.figure import Figure

MODEL, MEASURED = "model", "measured"


@dataclass(frozen=True)
class Comparison:
    """Everything `drivefeel compare --measured` writes: the aligned measurement, the scoring
    window, the shared metrics config, both metrics dicts and the channel errors."""

    result: Any
    measurement: Measurement
    window: tuple[float, float]
    config: metrics.MetricsConfig
    model_metrics: dict[str, Any]
    measured_metrics: dict[str, Any]
    errors: dict[str, dict[str, Any]]

    def rows(self) -> list[tuple[str, str, float, float, float]]:
        """(metric, unit, model, measured, measured - model) for every scalar metric."""
        out = []
        for key, unit in metrics.UNITS.items():
            a, b = _number(self.model_metrics.get(key)), _number(self.measured_metrics.get(key))
            out.append((key, unit, a, b, b - a))
        return out


def compare(
    model: Any,
    log: str | os.PathLike[str],
    channel_map: ChannelMap | str | os.PathLike[str],
    result: Any = None,
) -> Comparison:
    """Simulate `model` (a drivefeel.Model of an experiment; or pass its `result`), read `log`
    through `channel_map`, align it by the map's [align] rule and score it: metrics of both
    with one config (`shared_config`), errors per mapped channel over the map's window."""
    cmap = as_map(channel_map)
    r = model.simulate() if result is None else result
    m = read_measurement(log, cmap, units=r.units)
    m = align_to_map(m, r, cmap)
    window = score_window(r, m, None, cmap)
    cfg = shared_config(model.metrics_config, m)
    return Comparison(
        result=r,
        measurement=m,
        window=window,
        config=cfg,
        model_metrics=experiment.compute_metrics(same_columns(r, m), cfg),
        measured_metrics=experiment.compute_metrics(m, cfg),
        errors=errors(r, m, None, window),
    )


def same_columns(result: Any, measurement: Measurement) -> dict[str, Any]:
    """The result's columns that the measurement has too, for the model's metrics: a log has
    no event log and no clutch slip unless mapped, so the model's metrics are computed from
    the same inputs (the shuffle, for one, restarts after a lock-up only where both see it)."""
    return {n: result[n] for n in measurement if n in result}


def shared_config(
    config: metrics.MetricsConfig | None, measurement: Measurement
) -> metrics.MetricsConfig:
    """The experiment's metrics config, with the measurement's grid rate as `sample_rate`
    when the config leaves it to each record (see the module docstring)."""
    cfg = config or metrics.MetricsConfig()
    if cfg.sample_rate is not None:
        return cfg
    rate = 1.0 / float(np.median(np.diff(measurement.time)))
    return dataclasses.replace(cfg, sample_rate=rate)


def figure(
    c: Comparison, path: str | os.PathLike[str] | None = None, title: str | None = None
) -> Figure:
    """The launch figure (`experiment.launch_figure`) of the model with the measurement
    overlaid: measured lines thin, grey-black and half transparent, labelled "measured",
    both runs' acceleration and jerk through the same filters; the scoring window shaded."""
    runs = [(MODEL, c.result), (MEASURED, c.measurement)]
    fig = experiment.launch_figure(runs, None, [c.config, c.config], title=title)
    for ax in fig.axes:
        for line in ax.get_lines():
            if str(line.get_label()).startswith(MEASURED):
                line.set_color("black")
                line.set_alpha(0.55)
                line.set_linewidth(0.7)
        ax.axvspan(*c.window, color="0.9", zorder=-1)
        if ax.get_legend() is not None:
            ax.legend(loc="best", fontsize="small")
    if path is not None:
        fig.savefig(Path(path), dpi=110)
    return fig


def comparison_csv(c: Comparison) -> str:
    lines = ["metric,unit,model,measured,difference"]
    for key, unit, a, b, d in c.rows():
        lines.append(f"{key},{unit},{_cell(a)},{_cell(b)},{_cell(d)}")
    return "\n".join(lines) + "\n"


def comparison_markdown(c: Comparison) -> str:
    lines = ["| metric | unit | model | measured | measured - model |", "|---|---|---|---|---|"]
    for key, unit, a, b, d in c.rows():
        lines.append(f"| {key} | {unit} | {_fmt(a)} | {_fmt(b)} | {_fmt(d)} |")
    return "\n".join(lines) + "\n"


def errors_csv(c: Comparison) -> str:
    """channel,unit,rms,peak,window_start,window_stop: one row per mapped model column."""
    lines = ["channel,unit,rms,peak,window_start,window_stop"]
    for name, e in c.errors.items():
        lines.append(
            f"{name},{e['unit']},{e['rms']!r},{e['peak']!r},{c.window[0]!r},{c.window[1]!r}"
        )
    return "\n".join(lines) + "\n"


def metrics_json(c: Comparison) -> dict[str, Any]:
    """metrics.json: both runs' metrics, the offset applied, the window and the errors."""
    return {
        MODEL: c.model_metrics,
        MEASURED: c.measured_metrics,
        "offset_s": c.measurement.offset,
        "window_s": list(c.window),
        "sample_rate_hz": c.config.sample_rate,
        "errors": c.errors,
    }


def _number(v: Any) -> float:
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def _cell(x: float) -> str:
    return repr(x) if math.isfinite(x) else ""


def _fmt(x: float) -> str:
    return f"{x:.4g}" if math.isfinite(x) else "-"
