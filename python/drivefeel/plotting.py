"""Plots of results (matplotlib, Agg canvas: no display needed, no pyplot state)."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure


@dataclass(frozen=True)
class Family:
    """A physical quantity family: the columns that share one subplot."""

    key: str
    label: str
    quantities: tuple[str, ...]
    prefix: bool = False  # match quantities that start with one of `quantities`

    def matches(self, quantity: str) -> bool:
        if self.prefix:
            return quantity.startswith(self.quantities)
        return quantity in self.quantities


# Subplot order. A column belongs to the first family whose quantity matches the part of its
# name after the last dot (`clutch1.w_rel` -> `w_rel`).
FAMILIES: tuple[Family, ...] = (
    Family("speed", "speed [rad/s]", ("w", "w_rel")),
    Family("torque", "torque [N·m]", ("tau",)),
    Family("mode", "mode", ("mode",)),
    Family("angle", "angle [rad]", ("phi",), prefix=True),
    Family("acceleration", "acceleration", ("a", "a_rel")),
    Family("velocity", "velocity [m/s]", ("v", "v_rel")),
    Family("force", "force [N]", ("f",)),
    Family("position", "position [m]", ("s", "s_rel")),
    Family("normal_force", "normal force [N]", ("fn",)),
    Family("signal", "signal", ("y",)),
)

# MSL friction mode codes.
MODE_TICKS: dict[int, str] = {-1: "-1 backward", 0: "0 stuck", 1: "+1 forward", 2: "2 free"}


def quantity_of(name: str) -> str:
    """`J1.w` -> `w`; a name without a dot is its own quantity."""
    return name.rsplit(".", 1)[-1]


def group_columns(names: Sequence[str]) -> list[tuple[str, str, list[str]]]:
    """Group column names into (family key, axis label, names) in subplot order. Columns of
    no known family get one subplot per quantity, after the known families."""
    known: dict[str, list[str]] = {f.key: [] for f in FAMILIES}
    other: dict[str, list[str]] = {}
    for n in names:
        if n == "time":
            continue
        q = quantity_of(n)
        fam = next((f for f in FAMILIES if f.matches(q)), None)
        if fam is not None:
            known[fam.key].append(n)
        else:
            other.setdefault(q, []).append(n)
    groups = [(f.key, f.label, known[f.key]) for f in FAMILIES if known[f.key]]
    groups += [(q, q, ns) for q, ns in other.items()]
    return groups


def plot_result(
    result: Mapping[str, npt.NDArray[np.float64]],
    path: str | os.PathLike[str] | None = None,
    columns: Sequence[str] | None = None,
    title: str | None = None,
) -> Figure:
    """One subplot per quantity family, against time, sharing the time axis."""
    if isinstance(columns, str):
        columns = [columns]
    names = list(result.keys()) if columns is None else list(columns)
    for n in names:
        _ = result[n]  # KeyError (with a suggestion) for an unknown column
    groups = group_columns(names)
    if not groups:
        raise ValueError("nothing to plot: the result has no columns besides 'time'")
    if title is None:
        title = getattr(result, "model_name", None)

    time = result["time"]
    fig = Figure(figsize=(10.0, max(3.0, 2.4 * len(groups) + 0.8)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(groups), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (key, label, ns) in zip(axes, groups, strict=True):
        for n in ns:
            ax.plot(time, result[n], label=n, linewidth=1.0)
        ax.set_ylabel(label)
        ax.grid(True, linewidth=0.4, alpha=0.6)
        if key == "mode":
            ax.set_yticks(list(MODE_TICKS), list(MODE_TICKS.values()))
            ax.set_ylim(-1.4, 2.4)
        if len(ns) <= 16:
            ax.legend(loc="best", fontsize="small", ncols=1 if len(ns) <= 4 else 2)
    axes[-1].set_xlabel("time [s]")
    if len(time) and time[-1] > time[0]:
        axes[-1].set_xlim(float(time[0]), float(time[-1]))
    if title:
        fig.suptitle(title)
    if path is not None:
        fig.savefig(Path(path), dpi=110)
    return fig
