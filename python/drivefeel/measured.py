"""Measured data beside simulated data: a measurement's channels under drivefeel's names and SI
units on one time grid (`Measurement`), and a result's columns at a measurement's times
(`on_grid`). Reading logger files (MDF4, CSV) with a channel map: `read_measurement`."""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import numpy as np
import numpy.typing as npt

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
            raise ValueError("a measurement needs a 1-D time axis of at least two points")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
            raise ValueError("the measurement's time axis must be finite and strictly increasing")
        cols: dict[str, Array] = {"time": t}
        for name, values in columns.items():
            if name == "time":
                continue
            y = np.array(values, dtype=np.float64)
            if y.shape != t.shape:
                raise ValueError(f"channel {name!r}: {y.size} values for {t.size} time points")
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
        """The points with start <= time <= stop (at least two, else a ValueError)."""
        t = self.time
        keep = (t >= start) & (t <= stop)
        if np.count_nonzero(keep) < 2:
            raise ValueError(
                f"the window [{start:g}, {stop:g}] s holds fewer than two points of the "
                f"measurement (it covers [{t[0]:g}, {t[-1]:g}] s)"
            )
        return Measurement(
            t[keep],
            {n: self._columns[n][keep] for n in self._names[1:]},
            self._units,
            file=self._file,
            offset=self._offset,
        )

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
        raise ValueError(
            f"times {tq.min():g} to {tq.max():g} s lie outside the result ({t[0]:g} to {t[-1]:g} s)"
        )
    # np.interp needs increasing abscissae: keep the last row of each repeated time (the
    # value after the event), which also makes an exact event time take the after-value.
    last = np.ones(t.size, dtype=bool)
    last[:-1] = t[1:] != t[:-1]
    return np.interp(tq, t[last], y[last])
