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
    beside `path`, then renamed (`store.publish`): no half-written log."""
    from asammdf import MDF, Signal

    cmap = as_map(channel_map)
    units = dict(getattr(result, "units", {}) or {})
    rng = np.random.default_rng(seed)
    t_model = np.asarray(result["time"], dtype=np.float64)
    groups: dict[float, list[Any]] = {}
    for col, ch in cmap.channels.items():
        hz = float(rate[col] if isinstance(rate, Mapping) else rate)
        t_log = _clock(hz, offset, float(t_model[0]), float(t_model[-1]))
        unit = ch.unit if ch.unit is not None else units.get(col, "")
        y = _sample(result, col, t_log - offset, units.get(col, ""), unit)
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


def _clock(rate: float, offset: float, t0: float, t1: float) -> Array:
    """The logger's sample times (its own clock) covering model time [t0, t1]."""
    if not (math.isfinite(rate) and rate > 0.0):
        raise ValueError(f"rate must be a positive number of Hz, got {rate!r}")
    k0 = math.ceil((t0 + offset) * rate - 1e-9)
    k1 = math.floor((t1 + offset) * rate + 1e-9)
    return np.arange(k0, k1 + 1, dtype=np.float64) / rate


def _sample(result: Any, col: str, t: Array, source: str, target: str) -> Array:
    """Column `col` at model times `t` (clipped to the result), in unit `target`."""
    from drivefeel.measured import on_grid

    tr = np.asarray(result["time"], dtype=np.float64)
    y = on_grid(result, col, np.clip(t, tr[0], tr[-1]))
    if not source and not target:
        return y
    return unitconv.convert(y, source, target)
