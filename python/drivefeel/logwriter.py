"""A synthetic logger file from a simulated result: the inverse of `read_measurement`.

`write_log` renames the result's columns to a channel map's logger names, converts them into
the map's logger units, samples them as a data logger would (its own clock, one rate per
channel or one for all), shifts the time by an offset, adds Gaussian noise and writes MDF4 with
the units (asammdf). It makes the test measurements of drivefeel and the shipped
examples/measured/LaunchLog.mf4 (scripts/make-launch-log.py), and lets a user test a pipeline
on a log whose truth is known.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from drivefeel import unitconv
from drivefeel.channelmap import ChannelMap, as_map
from drivefeel.store import publish

Array = npt.NDArray[np.float64]
#: The recording start stamped into the file's header (asammdf would put the wall clock).
START = datetime(2026, 1, 1, tzinfo=UTC)


def write_log(
    result: Any,
    path: str | os.PathLike[str],
    channel_map: ChannelMap | Mapping[str, Any] | str | os.PathLike[str],
    *,
    rate: float | Mapping[str, float] = 100.0,
    offset: float = 0.0,
    noise: Mapping[str, float] | None = None,
    seed: int = 0,
) -> Path:
    """Write the map's channels of `result` (a drivefeel.Result, or any mapping with "time"
    and a `units` attribute) as an MDF4 file at `path` and return its path.

    Each channel is sampled at `rate` Hz (a dict: per drivefeel column, default 100 Hz) on the
    logger's clock: logger time = model time + `offset` (s), samples at whole multiples of
    1/rate from the first one at or after `offset` to the end of the result. Values are in the
    map's logger unit (`unit`, else the result's unit), plus Gaussian noise of standard
    deviation `noise[column]` in that unit (numpy default_rng(`seed`), drawn channel by channel
    in map order). Channels of one rate share a data group. Written through a temporary file
    beside `path`, then renamed (`store.publish`): no half-written log. A column the result
    lacks, a rate that is no positive number and a unit that does not convert raise a
    MeasurementError naming the map's key."""
    from asammdf import MDF, Signal

    cmap = as_map(channel_map)
    units = dict(getattr(result, "units", {}) or {})
    rng = np.random.default_rng(seed)
    t_model = np.asarray(result["time"], dtype=np.float64)
    groups: dict[float, list[Any]] = {}
    for col, ch in cmap.channels.items():
        hz = _rate(cmap, col, rate)
        t_log = _clock(hz, offset, float(t_model[0]), float(t_model[-1]))
        unit = ch.unit if ch.unit is not None else units.get(col, "")
        y = _sample(cmap, result, col, t_log - offset, units.get(col, ""), unit)
        sigma = float((noise or {}).get(col, 0.0))
        if sigma > 0.0:
            y = y + rng.normal(0.0, sigma, y.size)
        groups.setdefault(hz, []).append(Signal(y, t_log, name=ch.name, unit=unit))
    out = Path(path)
    mdf = MDF(version="4.10")
    mdf.header.start_time = START  # fixed: only the file history's save time varies
    try:
        for hz, signals in groups.items():
            mdf.append(signals, comment=f"drivefeel write_log, {hz:g} Hz")
        publish(out, lambda tmp: _save(mdf, tmp))
    finally:
        mdf.close()
    return out


def _save(mdf: Any, path: Path) -> None:
    with path.open("wb") as f:  # a file object: asammdf would force the suffix .mf4
        mdf.save(f, overwrite=True)


def _rate(cmap: ChannelMap, col: str, rate: float | Mapping[str, float]) -> float:
    """The sample rate (Hz) of column `col`: `rate`, or `rate[col]` for a dict."""
    hz = rate.get(col) if isinstance(rate, Mapping) else rate
    if (
        isinstance(hz, bool)
        or not isinstance(hz, int | float)
        or not (math.isfinite(hz) and hz > 0)
    ):
        raise cmap.error(
            f"write_log: rate must be a positive number of Hz, got {hz!r}", f"channels.{col}"
        )
    return float(hz)


def _clock(rate: float, offset: float, t0: float, t1: float) -> Array:
    """The logger's sample times (its own clock) covering model time [t0, t1]."""
    k0 = math.ceil((t0 + offset) * rate - 1e-9)
    k1 = math.floor((t1 + offset) * rate + 1e-9)
    return np.arange(k0, k1 + 1, dtype=np.float64) / rate


def _sample(cmap: ChannelMap, result: Any, col: str, t: Array, source: str, target: str) -> Array:
    """Column `col` at model times `t` (clipped to the result), in unit `target`."""
    from drivefeel.measured import on_grid

    if col not in result:
        raise cmap.error(f"write_log: the result has no column '{col}'", f"channels.{col}")
    tr = np.asarray(result["time"], dtype=np.float64)
    y = on_grid(result, col, np.clip(t, tr[0], tr[-1]))
    if not source and not target:
        return y
    try:
        return unitconv.convert(y, source, target)
    except unitconv.UnitError as e:
        raise cmap.error(f"write_log: '{col}': {e}", f"channels.{col}") from None
