"""Experiments: a vehicle, driver inputs, settings and metrics in one file.

Docs: docs/vehicle-templates.md.

The Rust core expands the experiment's vehicle template into elements, and `drivefeel.load`
checks the experiment's `[metrics]` table (`Model.metrics_config`); this module computes the
driveability metrics on a result with that table (with the shift and clutch-engagement metrics
of `drivefeel.shifts`), and draws the launch figures: the overview of `drivefeel run` (driver
demands, speeds, acceleration, jerk), and for `drivefeel compare` the source paper's Figure 9
(accelerator demand; engine and gearbox input speeds; longitudinal acceleration; clutch
demand), Figure 10 (longitudinal jerk) and Figure 11 (the converter launch: demands, impeller and
turbine speeds, acceleration, jerk), with the table of delay, peak acceleration and jerk.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from drivefeel import metrics

if TYPE_CHECKING:
    from matplotlib.figure import Figure

Array = npt.NDArray[np.float64]

# Result columns an experiment's default outputs provide (the core's model/vehicle.rs).
ACCEL = "chassis.a"
SPEED = "chassis.v"
PEDAL = "pedal.y"
RPM = 30.0 / np.pi
# Speed panel: (column, line style): the engine, the single-clutch car's gearbox input shaft,
# the dual-clutch car's two.
SPEED_LINES = (
    ("engine.w", "-"),
    ("gearset_in.w", "--"),
    ("gearset_in1.w", "--"),
    ("gearset_in2.w", ":"),
)
# Clutch demand: the first present of these (the dual-clutch car's K2 demand drawn with K1's).
CLUTCH_DEMANDS = ("gear_selection.demand_K1", "clutch.y")


def compute_metrics(
    result: Mapping[str, Array], config: metrics.MetricsConfig | None = None
) -> dict[str, Any]:
    """The driveability metrics of an experiment's result (columns of model/vehicle.rs's outputs),
    with `config`; without one, a `drivefeel.Result`'s own experiment `[metrics]` table (as
    `drivefeel run` uses it), else the defaults. The flat launch metrics of
    `metrics.UNITS`, then `shifts` (one dict per gear change, keys `metrics.SHIFT_UNITS`) and
    `clutch_engagements` (keys `metrics.ENGAGEMENT_UNITS`), then `notes`. The shuffle is
    measured after the last lock-up or shift inside its window (`shifts.event_times`)."""
    from drivefeel import shifts

    if config is None:
        config = getattr(result, "metrics_config", None)
    cfg = config or metrics.MetricsConfig()
    for name in (ACCEL, SPEED):
        if name not in result:
            raise KeyError(f"the result has no column '{name}': list it in [simulation] outputs")
    engs = shifts.engagements(result, cfg)
    shift_list = shifts.shifts(result, result[ACCEL], cfg, engs)
    m = metrics.compute(
        result["time"],
        result[ACCEL],
        pedal=result[PEDAL] if PEDAL in result else None,
        v=result[SPEED],
        config=cfg,
        events=shifts.event_times(result, shift_list, engs, cfg),
    )
    return {**m, "shifts": shift_list, "clutch_engagements": engs, "notes": dict(m.notes)}


def _series(result: Mapping[str, Array], name: str) -> Array | None:
    return result[name] if name in result else None


def _configs(
    config: metrics.MetricsConfig | Sequence[metrics.MetricsConfig] | None, n: int
) -> list[metrics.MetricsConfig]:
    """One metrics config per run: the sequence given, or one config (default) for all."""
    if isinstance(config, Sequence):
        if len(config) != n:
            raise ValueError(f"{len(config)} metrics configs for {n} runs")
        return list(config)
    return [config or metrics.MetricsConfig()] * n


def _figure(panels: int, height: float) -> tuple[Figure, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(panels, 1, sharex=True, squeeze=False)[:, 0]


def _finish(
    fig: Figure,
    ax: Any,
    ylabels: Sequence[str],
    path: str | os.PathLike[str] | None,
    title: str | None,
) -> Figure:
    for a, yl in zip(ax, ylabels, strict=True):
        a.set_ylabel(yl)
        a.grid(True, linewidth=0.4, alpha=0.6)
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="best", fontsize="small")
    ax[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    if path is not None:
        fig.savefig(Path(path), dpi=110)
    return fig


def _filtered(r: Mapping[str, Array], cfg: metrics.MetricsConfig) -> dict[str, Array] | None:
    """The run's acceleration and jerk as the metrics see them (None without chassis.a)."""
    if ACCEL not in r or metrics.too_short(r["time"], cfg) is not None:
        return None
    return metrics.signals(r["time"], r[ACCEL], cfg)


def launch_figure(
    runs: Sequence[tuple[str, Mapping[str, Array]]],
    path: str | os.PathLike[str] | None = None,
    config: metrics.MetricsConfig | Sequence[metrics.MetricsConfig] | None = None,
    title: str | None = None,
) -> Figure:
    """Pedal and demands; engine and gearbox input speeds; acceleration; jerk; one line per
    run (the overview `drivefeel run` draws). Acceleration and jerk are drawn filtered as the
    metrics see them (`metrics.signals`), with one config for all runs or one per run (as
    `drivefeel compare` passes them: each experiment's own [metrics] table)."""
    configs = _configs(config, len(runs))
    fig, ax = _figure(4, 10.0)
    for (label, r), cfg in zip(runs, configs, strict=True):
        t = r["time"]
        for name, style in (("pedal", "-"), ("brake", ":"), ("clutch", "--")):
            y = _series(r, f"{name}.y")
            if y is not None:
                ax[0].plot(t, y, style, linewidth=1.0, label=f"{label} {name}")
        for name, style in SPEED_LINES:
            y = _series(r, name)
            if y is not None:
                ax[1].plot(t, y * RPM, style, linewidth=1.0, label=f"{label} {name}")
        sig = _filtered(r, cfg)
        if sig is not None:
            ax[2].plot(sig["t"], sig["a_f"], linewidth=1.0, label=f"{label} a_x (filtered)")
            ax[3].plot(sig["t"], sig["jerk"], linewidth=1.0, label=f"{label} jerk")
    ylabels = ("demand [-]", "speed [rpm]", "acceleration [m/s²]", "jerk [m/s³]")
    return _finish(fig, ax, ylabels, path, title)


def fig9(
    runs: Sequence[tuple[str, Mapping[str, Array]]],
    path: str | os.PathLike[str] | None = None,
    config: metrics.MetricsConfig | Sequence[metrics.MetricsConfig] | None = None,
    title: str | None = None,
) -> Figure:
    """The source paper's Figure 9, every run overlaid in its own colour: driver accelerator
    demand (`pedal.y`); engine speed (`engine.w`) and gearbox input speed(s) (`gearset_in.w`,
    or `gearset_in1.w` and `gearset_in2.w`), in rpm; longitudinal acceleration (`chassis.a`,
    filtered as the metrics filter it); clutch demand (`gear_selection.demand_K1` and `_K2`,
    else `clutch.y`). Missing columns are left out."""
    configs = _configs(config, len(runs))
    fig, ax = _figure(4, 10.0)
    for i, ((label, r), cfg) in enumerate(zip(runs, configs, strict=True)):
        color, t = f"C{i % 10}", r["time"]
        if PEDAL in r:
            ax[0].plot(t, r[PEDAL], color=color, linewidth=1.0, label=f"{label} pedal")
        for name, style in SPEED_LINES:
            if name in r:
                ax[1].plot(
                    t, r[name] * RPM, style, color=color, linewidth=1.0, label=f"{label} {name}"
                )
        sig = _filtered(r, cfg)
        if sig is not None:
            ax[2].plot(sig["t"], sig["a_f"], color=color, linewidth=1.0, label=label)
        for name, style in _clutch_demands(r):
            ax[3].plot(t, r[name], style, color=color, linewidth=1.0, label=f"{label} {name}")
    ylabels = ("accelerator [-]", "speed [rpm]", "acceleration [m/s²]", "clutch demand [-]")
    return _finish(fig, ax, ylabels, path, title)


def _clutch_demands(r: Mapping[str, Array]) -> list[tuple[str, str]]:
    """(column, line style) of the clutch demand lines of Figure 9's last panel."""
    first = next((n for n in CLUTCH_DEMANDS if n in r), None)
    if first is None:
        return []
    lines = [(first, "-")]
    if first == CLUTCH_DEMANDS[0] and "gear_selection.demand_K2" in r:
        lines.append(("gear_selection.demand_K2", "--"))
    return lines


def fig10(
    runs: Sequence[tuple[str, Mapping[str, Array]]],
    path: str | os.PathLike[str] | None = None,
    config: metrics.MetricsConfig | Sequence[metrics.MetricsConfig] | None = None,
    title: str | None = None,
) -> Figure:
    """The source paper's Figure 10: the longitudinal jerk of every run, d/dt of `chassis.a`
    through the metrics' jerk filter (`metrics.signals`, each run with its own config)."""
    configs = _configs(config, len(runs))
    fig, ax = _figure(1, 4.5)
    for i, ((label, r), cfg) in enumerate(zip(runs, configs, strict=True)):
        sig = _filtered(r, cfg)
        if sig is not None:
            cut = "unfiltered" if cfg.jerk_cutoff is None else f"{cfg.jerk_cutoff:g} Hz"
            ax[0].plot(
                sig["t"], sig["jerk"], color=f"C{i % 10}", linewidth=1.0, label=f"{label} ({cut})"
            )
    return _finish(fig, ax, ("jerk [m/s³]",), path, title)


# Figure 11's speed lines: (column, name in the legend, colour): the impeller turns with the
# crank, the turbine with the gearbox input.
CONVERTER_SPEEDS = (("engine.w", "impeller", "C0"), ("gearset_in.w", "turbine", "C1"))
# Figure 11's driver demands: (column, name, colour).
DEMANDS = (("pedal.y", "pedal", "C2"), ("brake.y", "brake", "C3"))
# Line style of each run in Figure 11: the first (the steady converter) solid, the second (the
# dynamic one) dashed, then dotted and dash-dotted.
RUN_STYLES = ("-", "--", ":", "-.")


def fig11(
    runs: Sequence[tuple[str, Mapping[str, Array]]],
    path: str | os.PathLike[str] | None = None,
    config: metrics.MetricsConfig | Sequence[metrics.MetricsConfig] | None = None,
    title: str | None = None,
) -> Figure:
    """The source paper's Figure 11 (the steady against the dynamic converter launch): driver
    demands (`pedal.y`, `brake.y`); impeller and turbine speeds (`engine.w`, `gearset_in.w`) in
    rpm; longitudinal acceleration and jerk as the metrics filter them. One colour per quantity,
    one line style per run: the first solid, the second (the dynamic converter in
    examples/paper/ATLaunch*.toml) dashed. Missing columns are left out."""
    configs = _configs(config, len(runs))
    fig, ax = _figure(4, 10.0)
    for i, ((label, r), cfg) in enumerate(zip(runs, configs, strict=True)):
        style, t = RUN_STYLES[i % len(RUN_STYLES)], r["time"]
        for name, what, color in DEMANDS:
            if name in r:
                ax[0].plot(t, r[name], style, color=color, linewidth=1.0, label=f"{label} {what}")
        for name, what, color in CONVERTER_SPEEDS:
            if name in r:
                y = r[name] * RPM
                ax[1].plot(t, y, style, color=color, linewidth=1.0, label=f"{label} {what}")
        sig = _filtered(r, cfg)
        if sig is not None:
            ax[2].plot(sig["t"], sig["a_f"], style, color="C4", linewidth=1.0, label=label)
            ax[3].plot(sig["t"], sig["jerk"], style, color="C5", linewidth=1.0, label=label)
    ylabels = ("demand [-]", "speed [rpm]", "acceleration [m/s²]", "jerk [m/s³]")
    return _finish(fig, ax, ylabels, path, title)


# The comparison table: (metric key, column title, unit).
COMPARISON: tuple[tuple[str, str, str], ...] = (
    ("delay_time", "delay", "s"),
    ("a_peak", "peak acceleration", "m/s^2"),
    ("jerk_max", "peak jerk", "m/s^3"),
)


def comparison(values: Mapping[str, Mapping[str, Any]]) -> list[tuple[str, list[float]]]:
    """Rows of the comparison table: each run's delay, peak acceleration and jerk (the keys
    of `COMPARISON`), then for every run after the first the ratios run / first run."""
    rows = [
        (label, [_number(m.get(key)) for key, _, _ in COMPARISON]) for label, m in values.items()
    ]
    if not rows:
        return rows
    first_label, first = rows[0]
    ratios = [
        (f"{label} / {first_label}", [_ratio(v, v0) for v, v0 in zip(vals, first, strict=True)])
        for label, vals in rows[1:]
    ]
    return rows + ratios


def _number(v: Any) -> float:
    return float(v) if isinstance(v, int | float) else float("nan")


def _ratio(v: float, v0: float) -> float:
    return v / v0 if np.isfinite(v) and np.isfinite(v0) and v0 != 0.0 else float("nan")


def _headers() -> list[str]:
    return ["run"] + [f"{title} [{unit}]" for _, title, unit in COMPARISON]


def comparison_csv(rows: Sequence[tuple[str, Sequence[float]]]) -> str:
    """The comparison table as CSV (a ratio row's cells are ratios, unit 1); NaN is empty."""
    lines = [",".join(_headers())]
    for label, vals in rows:
        lines.append(",".join([label] + [repr(v) if np.isfinite(v) else "" for v in vals]))
    return "\n".join(lines) + "\n"


def comparison_markdown(rows: Sequence[tuple[str, Sequence[float]]]) -> str:
    """The comparison table as a Markdown table (4 significant digits; NaN is '-'), and a line
    saying what the ratio rows are."""
    head = _headers()
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, vals in rows:
        cells = [f"{v:.4g}" if np.isfinite(v) else "-" for v in vals]
        lines.append("| " + " | ".join([label, *cells]) + " |")
    if len(rows) > 1:
        lines += ["", "Rows `B / A`: the value of run B over that of run A (a ratio, no unit)."]
    return "\n".join(lines) + "\n"


def metrics_table(rows: Sequence[tuple[str, Mapping[str, Any]]]) -> str:
    """A plain-text table: one line per metric, one column per run."""
    names: list[str] = []
    for _, m in rows:
        names += [k for k, v in m.items() if k not in names and isinstance(v, int | float)]
    width = max([len(n) for n in names] + [6])
    head = f"{'metric':<{width}}  " + "  ".join(f"{label:>14}" for label, _ in rows)
    lines = [head, "-" * len(head)]
    for n in names:
        cells = []
        for _, m in rows:
            v = m.get(n)
            cells.append(f"{v:>14.5g}" if isinstance(v, int | float) else f"{'-':>14}")
        lines.append(f"{n:<{width}}  " + "  ".join(cells))
    return "\n".join(lines)
