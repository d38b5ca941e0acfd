"""Measured data beside simulated data: a measurement's channels under drivefeel's names and SI
units on one time grid (`Measurement`), and a result's columns at a measurement's times
(`on_grid`). Reading logger files (MDF4, CSV) with a channel map: `read_measurement`; putting
the measurement on the model's time axis: `Measurement.aligned`, `align_to_map`; error per
channel over a window: `errors`; a synthetic log from a result: `write_log`.
Docs: docs/measured-data.md. Map files: `drivefeel.channelmap`; units: `drivefeel.unitconv`."""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from drivefeel import unitconv
from drivefeel.channelmap import (
    Align,
    Channel,
    ChannelMap,
    MeasurementError,
    as_map,
    measurement_error,
    read_map,
)
from drivefeel.errors import nearest
from drivefeel.logreader import read_raw
from drivefeel.logwriter import write_log

__all__ = [
    "Align",
    "Channel",
    "ChannelMap",
    "Measurement",
    "MeasurementError",
    "align_to_map",
    "crossing",
    "errors",
    "on_grid",
    "read_map",
    "read_measurement",
    "score_window",
    "write_log",
]

Array = npt.NDArray[np.float64]


class Measurement(Mapping[str, Array]):
    """A measurement as drivefeel sees it: a read-only mapping from drivefeel's column names
    (`chassis.v`, `engine.w`) to float64 arrays in SI units (`units`), all on one strictly
    increasing time grid `time` (s, "time" is a column too), already shifted by `offset` (s)
    so that its time axis is the model's. `file` names the source (None when built from
    arrays). A `Result`-like mapping: the metrics and figures that take a result take it."""

    __slots__ = ("_columns", "_file", "_names", "_offset", "_units")

    def __init__(
        self,
        time: npt.ArrayLike,
        columns: Mapping[str, npt.ArrayLike],
        units: Mapping[str, str] | None = None,
        *,
        file: str | None = None,
        offset: float = 0.0,
    ) -> None:
        t = np.array(time, dtype=np.float64)
        if t.ndim != 1 or t.size < 2:
            raise measurement_error(file, "a measurement needs a 1-D time axis of two points")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
            raise measurement_error(file, "the time axis must be finite and strictly increasing")
        cols: dict[str, Array] = {"time": t}
        for name, values in columns.items():
            if name == "time":
                continue
            y = np.array(values, dtype=np.float64)
            if y.shape != t.shape:
                raise measurement_error(
                    file, f"channel '{name}': {y.size} values for {t.size} time points"
                )
            cols[name] = y
        units = dict(units or {})
        self._names: tuple[str, ...] = tuple(cols)
        self._columns = cols
        self._units = {n: "s" if n == "time" else units.get(n, "") for n in self._names}
        self._file = file
        self._offset = float(offset)

    def __getitem__(self, name: str) -> Array:
        try:
            return self._columns[name]
        except KeyError:
            raise KeyError(f"the measurement has no channel {name!r}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    @property
    def time(self) -> Array:
        return self._columns["time"]

    @property
    def names(self) -> list[str]:
        return list(self._names)

    @property
    def units(self) -> dict[str, str]:
        """SI unit of every channel ("" where it has none, "s" for time)."""
        return dict(self._units)

    @property
    def file(self) -> str | None:
        return self._file

    @property
    def offset(self) -> float:
        """The shift (s) added to the logger's time to put it on the model's time axis."""
        return self._offset

    def window(self, start: float, stop: float) -> Measurement:
        """The points with start <= time <= stop (at least two, else a MeasurementError)."""
        t = self.time
        keep = (t >= start) & (t <= stop)
        if np.count_nonzero(keep) < 2:
            raise measurement_error(
                self._file,
                f"the window [{start:g}, {stop:g}] s holds fewer than two points of the "
                f"measurement (it covers [{t[0]:g}, {t[-1]:g}] s)",
            )
        return Measurement(
            t[keep],
            {n: self._columns[n][keep] for n in self._names[1:]},
            self._units,
            file=self._file,
            offset=self._offset,
        )

    def shifted(self, offset: float) -> Measurement:
        """The same measurement with `offset` (s) added to its time axis (and to `offset`)."""
        return Measurement(
            self.time + offset,
            {n: self._columns[n] for n in self._names[1:]},
            self._units,
            file=self._file,
            offset=self._offset + offset,
        )

    def aligned(
        self,
        result: Mapping[str, Array],
        channel: str,
        threshold: float,
        band: float | None = None,
    ) -> Measurement:
        """This measurement shifted so that the first rising crossing of `channel` at
        `threshold` (SI units) falls at the simulated one (`crossing`, same rule on both); its
        `offset` then says the total shift applied to the logger's time."""
        for side, names in (("measurement", self), ("result", result)):
            if channel not in names:
                raise measurement_error(
                    self._file, f"cannot align: the {side} has no channel '{channel}'", key="align"
                )
        mine = crossing(self.time, self[channel], threshold, band)
        theirs = crossing(result["time"], result[channel], threshold, band)
        for side, t in (("measured", mine), ("simulated", theirs)):
            if t is None:
                raise measurement_error(
                    self._file,
                    f"the {side} '{channel}' never rises through {threshold:g}: cannot align",
                    key="align.threshold",
                )
        assert mine is not None and theirs is not None
        return self.shifted(theirs - mine)

    def __repr__(self) -> str:
        src = f" from {self._file}" if self._file else ""
        t = self.time
        return (
            f"<drivefeel.Measurement{src}: {len(self._names) - 1} channels, {t.size} points, "
            f"{t[0]:g} to {t[-1]:g} s>"
        )


def on_grid(result: Mapping[str, Array], name: str, time: npt.ArrayLike) -> Array:
    """Column `name` of a result at the given times, by linear interpolation. A result holds
    both sides of every event at one repeated time; a requested time equal to an event's
    takes the value after it. Times outside the result are an error (no extrapolation)."""
    t = np.asarray(result["time"], dtype=np.float64)
    y = np.asarray(result[name], dtype=np.float64)
    tq = np.asarray(time, dtype=np.float64)
    if tq.size and (tq.min() < t[0] or tq.max() > t[-1]):
        raise MeasurementError(
            f"times {tq.min():g} to {tq.max():g} s lie outside the result ({t[0]:g} to {t[-1]:g} s)"
        )
    # np.interp needs increasing abscissae: keep the last row of each repeated time (the
    # value after the event), which also makes an exact event time take the after-value.
    last = np.ones(t.size, dtype=bool)
    last[:-1] = t[1:] != t[:-1]
    return np.interp(tq, t[last], y[last])


def crossing(
    time: npt.ArrayLike, values: npt.ArrayLike, threshold: float, band: float | None = None
) -> float | None:
    """Time of the first rising crossing of `threshold` (None: there is none). The crossing
    is taken from a least-squares line through the contiguous samples around it whose values
    lie within `band` of the threshold (None: half of |threshold|), so that sensor noise on
    a ramp moves it by about sigma / (slope sqrt(n)) rather than sigma / slope; with fewer
    than three such samples, linear interpolation between the two that straddle it."""
    t = np.asarray(time, dtype=np.float64)
    y = np.asarray(values, dtype=np.float64)
    below = np.nonzero(y < threshold)[0]
    if below.size == 0:
        return None
    above = np.nonzero((y[1:] >= threshold) & (y[:-1] < threshold))[0]
    if above.size == 0:
        return None
    k = int(above[0]) + 1
    half = abs(threshold) / 2.0 if band is None else band
    near = np.abs(y - threshold) <= half
    lo, hi = k, k - 1
    while lo > 0 and near[lo - 1]:
        lo -= 1
    while hi + 1 < y.size and near[hi + 1]:
        hi += 1
    if hi - lo + 1 >= 3 and t[hi] > t[lo]:
        slope, icept = np.polyfit(t[lo : hi + 1], y[lo : hi + 1], 1)
        if slope > 0.0:
            return float((threshold - icept) / slope)
    t0, t1, y0, y1 = t[k - 1], t[k], y[k - 1], y[k]
    return float(t0 + (threshold - y0) * (t1 - t0) / (y1 - y0))


# Reading ------------------------------------------------------------------------------------


def read_measurement(
    path: str | os.PathLike[str],
    channels: Mapping[str, Any] | ChannelMap | str | os.PathLike[str] | None = None,
    *,
    map: ChannelMap | str | os.PathLike[str] | None = None,  # noqa: A002 - the map file
    grid: float | None = None,
    units: Mapping[str, str] | None = None,
) -> Measurement:
    """Read a logger file (MDF4 `.mf4`/`.mdf` through asammdf, or CSV) into a `Measurement`.

    `channels` (or `map=`) says which logger channel is which drivefeel column: a dict like a
    map file's [channels] table ({"chassis.v": {"name": "VehSpd", "unit": "km/h"}}), a
    `ChannelMap`, or the path of a map file (drivefeel.channelmap). Every channel is converted
    into drivefeel's SI unit (`units[column]` when given, e.g. a model's `Result.units`, else
    the SI unit of the logger unit's dimension: rpm -> rad/s, km/h -> m/s, g -> m/s^2,
    % -> 1) and resampled linearly onto one uniform grid (step `grid`, else the map's `grid`,
    else the smallest median step of the channels) over the time all channels cover. The time
    is the logger's, shifted only by a map's [align] offset. Bad input raises a
    MeasurementError naming the file, the map key and the channel."""
    cmap = _channel_map(channels, map)
    if grid is not None and not (math.isfinite(grid) and grid > 0.0):
        raise MeasurementError(f"read_measurement: grid must be a step > 0 s, got {grid!r}")
    if units is not None:
        _check_columns(cmap, units)
    raw = read_raw(Path(path), cmap)
    si = {col: _target_unit(cmap, col, raw[col][2], units, path) for col in cmap.channels}
    values = {col: _convert(cmap, col, raw[col], si[col], path) for col in cmap.channels}
    step = grid if grid is not None else cmap.grid
    t, cols = _resample(path, {c: (raw[c][0], values[c]) for c in cmap.channels}, step)
    offset = cmap.align.offset if cmap.align is not None and cmap.align.offset else 0.0
    return Measurement(t + offset, cols, si, file=str(path), offset=offset or 0.0)


def _channel_map(channels: Any, map_: Any) -> ChannelMap:
    if (channels is None) == (map_ is None):
        raise MeasurementError("read_measurement: give the channels or map= (exactly one)")
    return as_map(channels if channels is not None else map_, "read_measurement: channels")


def _check_columns(cmap: ChannelMap, units: Mapping[str, str]) -> None:
    """Every map key must be a column of the model (`units` holds the model's columns)."""
    for col in cmap.channels:
        if col not in units:
            hint = nearest(col, list(units), n=3, cutoff=0.6)
            raise cmap.error(f"'{col}' is not a column of the model{hint}", f"channels.{col}")


def _target_unit(
    cmap: ChannelMap, col: str, file_unit: str | None, units: Mapping[str, str] | None, path: Any
) -> str:
    logger = _logger_unit(cmap, col, file_unit, path)
    if units is not None and units.get(col, ""):
        return units[col]
    try:
        return unitconv.si_unit(logger)
    except unitconv.UnitError as e:
        raise cmap.error(f"channel '{cmap.channels[col].name}': {e}", f"channels.{col}") from None


def _logger_unit(cmap: ChannelMap, col: str, file_unit: str | None, path: Any) -> str:
    ch = cmap.channels[col]
    unit = ch.unit if ch.unit is not None else file_unit
    if unit is None or not unit.strip():
        raise cmap.error(
            f"channel '{ch.name}' of {path} has no unit: give unit = \"...\" in the map",
            f"channels.{col}",
        )
    return unit


def _convert(
    cmap: ChannelMap, col: str, raw: tuple[Array, Array, str | None], target: str, path: Any
) -> Array:
    ch = cmap.channels[col]
    try:
        return unitconv.convert(raw[1], _logger_unit(cmap, col, raw[2], path), target)
    except unitconv.UnitError as e:
        raise cmap.error(f"channel '{ch.name}' into '{col}': {e}", f"channels.{col}") from None


def _resample(
    path: Any, series: Mapping[str, tuple[Array, Array]], step: float | None
) -> tuple[Array, dict[str, Array]]:
    """All channels linearly interpolated onto one uniform grid over their common time."""
    start = max(float(t[0]) for t, _ in series.values())
    stop = min(float(t[-1]) for t, _ in series.values())
    if not stop > start:
        raise measurement_error(path, "the channels share no common time span")
    if step is None:
        step = min(float(np.median(np.diff(t))) for t, _ in series.values())
    n = int(np.floor((stop - start) / step * (1.0 + 1e-12))) + 1
    if n < 2:
        raise measurement_error(path, f"grid step {step:g} s leaves fewer than two points")
    t = start + step * np.arange(n)
    return t, {c: np.interp(t, tc, yc) for c, (tc, yc) in series.items()}


# Alignment and scores -----------------------------------------------------------------------


def align_to_map(
    measurement: Measurement, result: Mapping[str, Array], channel_map: ChannelMap
) -> Measurement:
    """The measurement on the model's time axis by the map's [align] rule: the event
    crossing (`Measurement.aligned`), or the offset (already applied by reading: returned as
    is), or no rule (as is)."""
    a: Align | None = channel_map.align
    if a is None or a.channel is None or a.threshold is None:
        return measurement
    if a.channel not in measurement:
        raise channel_map.error(
            f"'{a.channel}' is not a channel of the map's [channels]", "align.channel"
        )
    if a.channel not in result:
        raise channel_map.error(f"'{a.channel}' is not a column of the model", "align.channel")
    return measurement.aligned(result, a.channel, a.threshold, a.band)


def score_window(
    result: Mapping[str, Array],
    measurement: Measurement,
    window: tuple[float, float] | None = None,
    channel_map: ChannelMap | None = None,
) -> tuple[float, float]:
    """The window (model time, s) to score over: `window`, else the map's, else the overlap of
    model and measurement. A MeasurementError if the measurement does not cover it."""
    t, tm = np.asarray(result["time"]), measurement.time
    if window is None and channel_map is not None:
        window = channel_map.window
    if window is None:
        window = (max(float(t[0]), float(tm[0])), min(float(t[-1]), float(tm[-1])))
        if not window[1] > window[0]:
            raise measurement_error(
                measurement.file,
                "the measurement and the model do not overlap in time (after alignment)",
            )
        return window
    start, stop = window
    if not stop > start:
        raise MeasurementError(f"the window [{start:g}, {stop:g}] s: stop must be after start")
    if tm[0] > start or tm[-1] < stop:
        where = channel_map.file if channel_map is not None else measurement.file
        line = channel_map.line("window") if channel_map is not None else None
        raise measurement_error(
            where,
            f"the measurement {measurement.file} covers [{tm[0]:.4g}, {tm[-1]:.4g}] s of model "
            f"time, shorter than the window [{start:g}, {stop:g}] s",
            line,
            "window",
        )
    if t[0] > start or t[-1] < stop:
        raise measurement_error(
            channel_map.file if channel_map else None,
            f"the model runs [{t[0]:g}, {t[-1]:g}] s, shorter than the window "
            f"[{start:g}, {stop:g}] s",
            channel_map.line("window") if channel_map else None,
            "window",
        )
    return float(start), float(stop)


def errors(
    result: Mapping[str, Array],
    measurement: Measurement,
    names: list[str] | None = None,
    window: tuple[float, float] | None = None,
) -> dict[str, dict[str, Any]]:
    """{channel: {"rms", "peak", "unit"}}: the RMS and the largest absolute value of measured
    minus simulated (`on_grid`: the model at the measured times) over `window` (model time,
    s; default: the overlap), in the channel's SI unit. `names`: default every measured
    channel that the result has."""
    start, stop = score_window(result, measurement, window)
    m = measurement.window(start, stop)
    cols = names if names is not None else [n for n in m.names[1:] if n in result]
    for name in cols:
        if name not in m or name not in result:
            side = "measurement" if name not in m else "result"
            raise measurement_error(measurement.file, f"errors: the {side} has no channel '{name}'")
    out: dict[str, dict[str, Any]] = {}
    for name in cols:
        d = m[name] - on_grid(result, name, m.time)
        out[name] = {
            "rms": float(np.sqrt(np.mean(d * d))),
            "peak": float(np.max(np.abs(d))),
            "unit": m.units.get(name, ""),
        }
    return out
