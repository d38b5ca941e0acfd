"""Units of logged channels and their conversion to drivefeel's SI units.

A data logger writes `rpm`, `km/h`, `g`, `%`, `bar`, `Nm`; drivefeel's result columns are in
plain ASCII SI units (`rad/s`, `m/s`, `m/s^2`, `1`, `Pa`, `N m`; docs/model-format.md, "Units
of the outputs"). Every unit known here belongs to one dimension and converts to that
dimension's base unit by `base = value * scale + shift` (the shift only for temperatures), so
any two units of one dimension convert into each other and units of different dimensions
(km/h into rad/s) do not. Temperatures: drivefeel's oil temperature signal is in degC, so the
temperature dimension's drivefeel unit is `degC` (not K).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from drivefeel._core import ModelError

Array = npt.NDArray[np.float64]


class UnitError(ModelError):
    """A unit that is not known, or two units that do not convert into each other (a
    drivefeel.ModelError, so a ValueError)."""


@dataclass(frozen=True)
class Unit:
    dimension: str
    scale: float
    shift: float = 0.0


_PI30 = math.pi / 30.0
_DEG = math.pi / 180.0
_G = 9.80665

# (dimension, SI unit of drivefeel, {spelling: (scale, shift)}). The SI unit is listed first.
# fmt: off
_TABLE: tuple[tuple[str, str, dict[str, tuple[float, float]]], ...] = (
    ("time", "s", {"s": (1.0, 0.0), "ms": (1e-3, 0.0), "us": (1e-6, 0.0), "min": (60.0, 0.0),
                   "h": (3600.0, 0.0)}),
    ("angle", "rad", {"rad": (1.0, 0.0), "deg": (_DEG, 0.0), "°": (_DEG, 0.0)}),
    ("angular velocity", "rad/s", {"rad/s": (1.0, 0.0), "rpm": (_PI30, 0.0),
                                   "1/min": (_PI30, 0.0), "U/min": (_PI30, 0.0),
                                   "min^-1": (_PI30, 0.0), "deg/s": (_DEG, 0.0)}),
    ("angular acceleration", "rad/s^2", {"rad/s^2": (1.0, 0.0), "rad/s2": (1.0, 0.0),
                                         "rpm/s": (_PI30, 0.0), "deg/s^2": (_DEG, 0.0)}),
    ("length", "m", {"m": (1.0, 0.0), "mm": (1e-3, 0.0), "cm": (1e-2, 0.0), "km": (1e3, 0.0)}),
    ("velocity", "m/s", {"m/s": (1.0, 0.0), "km/h": (1 / 3.6, 0.0), "kph": (1 / 3.6, 0.0),
                         "kmh": (1 / 3.6, 0.0), "mph": (0.44704, 0.0)}),
    ("acceleration", "m/s^2", {"m/s^2": (1.0, 0.0), "m/s2": (1.0, 0.0), "m/s²": (1.0, 0.0),
                               "g": (_G, 0.0)}),
    ("jerk", "m/s^3", {"m/s^3": (1.0, 0.0), "m/s3": (1.0, 0.0), "m/s³": (1.0, 0.0)}),
    ("force", "N", {"N": (1.0, 0.0), "kN": (1e3, 0.0)}),
    ("torque", "N m", {"N m": (1.0, 0.0), "Nm": (1.0, 0.0), "N.m": (1.0, 0.0),
                       "N*m": (1.0, 0.0), "kNm": (1e3, 0.0), "kN m": (1e3, 0.0)}),
    ("pressure", "Pa", {"Pa": (1.0, 0.0), "kPa": (1e3, 0.0), "MPa": (1e6, 0.0),
                        "bar": (1e5, 0.0), "mbar": (1e2, 0.0), "psi": (6894.757293168, 0.0)}),
    ("power", "W", {"W": (1.0, 0.0), "kW": (1e3, 0.0), "PS": (735.49875, 0.0),
                    "hp": (745.6998715822702, 0.0)}),
    ("energy", "J", {"J": (1.0, 0.0), "kJ": (1e3, 0.0), "Wh": (3600.0, 0.0)}),
    ("mass", "kg", {"kg": (1.0, 0.0)}),
    ("temperature", "degC", {"degC": (1.0, 0.0), "°C": (1.0, 0.0), "C": (1.0, 0.0),
                             "K": (1.0, -273.15), "degF": (5 / 9, -32 * 5 / 9),
                             "°F": (5 / 9, -32 * 5 / 9)}),
    ("ratio", "1", {"1": (1.0, 0.0), "-": (1.0, 0.0), "%": (0.01, 0.0)}),
)
# fmt: on

UNITS: dict[str, Unit] = {
    spelling: Unit(dim, scale, shift)
    for dim, _, spellings in _TABLE
    for spelling, (scale, shift) in spellings.items()
}
"""Every known unit spelling with its dimension and its conversion to the dimension's base."""

SI: dict[str, str] = {dim: si for dim, si, _ in _TABLE}
"""drivefeel's unit of every dimension (`SI["angular velocity"] == "rad/s"`)."""


def lookup(unit: str) -> Unit:
    """The known unit `unit` (surrounding blanks ignored), else a UnitError."""
    u = unit.strip()
    if u in UNITS:
        return UNITS[u]
    raise UnitError(f"unknown unit {unit!r}")


def si_unit(unit: str) -> str:
    """drivefeel's SI unit of the dimension of `unit` (`rpm` -> `rad/s`, `%` -> `1`)."""
    return SI[lookup(unit).dimension]


def converter(source: str, target: str) -> tuple[float, float]:
    """(scale, shift) with `value_in_target = value_in_source * scale + shift`. An empty
    unit on one side (a result column whose unit drivefeel does not know, such as a signal's
    `.y`) stands for the SI unit of the other side's dimension. A UnitError when the units differ in
    dimension or one is unknown."""
    if not source.strip() and target.strip():
        source = SI[lookup(target).dimension]
    src = lookup(source)
    dst = lookup(target) if target.strip() else lookup(SI[src.dimension])
    if src.dimension != dst.dimension:
        raise UnitError(
            f"cannot convert {source!r} ({src.dimension}) into {target!r} ({dst.dimension})"
        )
    scale = src.scale / dst.scale
    return scale, (src.shift - dst.shift) / dst.scale


def convert(values: npt.ArrayLike, source: str, target: str) -> Array:
    """`values` in unit `source` converted into unit `target` (see `converter`)."""
    scale, shift = converter(source, target)
    return np.asarray(values, dtype=np.float64) * scale + shift
