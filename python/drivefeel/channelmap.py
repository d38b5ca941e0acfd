"""Channel maps: which logger channel is which drivefeel column, in which unit, and how the
measurement is put on the model's time axis (docs/measured-data.md).

A map file is TOML::

    [channels]                     # drivefeel column = logger channel (unit: the logger's)
    "chassis.v" = { name = "VehSpd_kmh", unit = "km/h" }
    "engine.w" = { name = "EngSpd" }          # unit: the file's own channel unit
    [align]                        # optional: an event, or a fixed offset (s)
    channel = "pedal.y"
    threshold = 0.05               # SI units of that column, rising crossing
    # offset = -2.345              # s added to the logger's time instead
    grid = 0.001                   # optional: resampling step (s)
    window = [1.0, 6.0]            # optional: model time (s) that compare and fit score

Errors are `MeasurementError` (a `drivefeel.ModelError`), one line naming the map file, the
line and the key, like the model loader's.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drivefeel._core import ModelError
from drivefeel.errors import key_lines, line_of, located

TOP_KEYS = ("channels", "align", "grid", "window")
ALIGN_KEYS = ("channel", "threshold", "band", "offset")
CHANNEL_KEYS = ("name", "unit")


class MeasurementError(ModelError):
    """A measurement or a channel map that cannot be used: one line naming the file (and the
    map's line and key, or the logger channel) and what is wrong."""


def measurement_error(
    file: str | os.PathLike[str] | None, message: str, line: int | None = None, key: str = ""
) -> MeasurementError:
    """'FILE:LINE: measurement error (key 'K'): MESSAGE', with the parts that are known."""
    return located(MeasurementError, "measurement", message, file, line, key)


@dataclass(frozen=True)
class Channel:
    """One entry of [channels]: drivefeel `column` read from logger channel `name`, whose
    values are in `unit` (None: the file's own unit for the channel)."""

    column: str
    name: str
    unit: str | None = None
    line: int | None = None


@dataclass(frozen=True)
class Align:
    """The [align] rule: the rising crossing of `channel` at `threshold` (SI units) put on the
    simulated one (line fit over the samples within `band` of the threshold; None: half the
    threshold), or a fixed `offset` (s) added to the logger's time."""

    channel: str | None = None
    threshold: float | None = None
    band: float | None = None
    offset: float | None = None
    line: int | None = None


@dataclass(frozen=True)
class ChannelMap:
    """A channel map (`read_map`, or `ChannelMap.from_dict` of a [channels]-like dict)."""

    channels: Mapping[str, Channel]
    align: Align | None = None
    grid: float | None = None
    window: tuple[float, float] | None = None
    file: str | None = None
    lines: Mapping[str, int] = field(default_factory=dict)

    def line(self, key: str) -> int | None:
        """Line of a key of the map file ('channels.chassis.v', 'grid'), if known."""
        return line_of(self.lines, key)

    def error(self, message: str, key: str = "") -> MeasurementError:
        """A MeasurementError at `key` of this map (its file and line)."""
        return measurement_error(self.file, message, self.line(key), key)

    @staticmethod
    def from_dict(
        data: Mapping[str, Any], file: str | None = None, lines: Mapping[str, int] | None = None
    ) -> ChannelMap:
        """A map from a dict shaped like the map file: {"channels": {...}, "align": {...},
        ...}; a plain {column: {name, unit}} dict (no "channels" key) is the [channels]
        table alone."""
        if "channels" not in data or not isinstance(data.get("channels"), Mapping):
            data = {"channels": data}
        return _Reader(file, dict(lines or {})).map(data)


def read_map(path: str | os.PathLike[str]) -> ChannelMap:
    """The channel map in the TOML file `path` (see the module docstring)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise measurement_error(p, f"cannot read the map file: {e.strerror or e}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise measurement_error(p, f"not valid TOML: {e}") from None
    return _Reader(str(p), key_lines(text)).map(data)


def as_map(spec: Any, who: str = "channel_map") -> ChannelMap:
    """A ChannelMap from a ChannelMap, the path of a map file (`read_map`) or a dict shaped
    like one (`ChannelMap.from_dict`); `who` names the argument in the error for anything
    else."""
    if isinstance(spec, ChannelMap):
        return spec
    if isinstance(spec, str | os.PathLike):
        return read_map(spec)
    if isinstance(spec, Mapping):
        return ChannelMap.from_dict(spec)
    raise MeasurementError(
        f"{who} must be a dict, a ChannelMap or a map file, got {type(spec).__name__}"
    )


class _Reader:
    """Checks a parsed map and builds the ChannelMap; every error names file, line and key."""

    def __init__(self, file: str | None, lines: dict[str, int]) -> None:
        self.file, self.lines = file, lines

    def fail(self, key: str, message: str) -> MeasurementError:
        return measurement_error(self.file, message, line_of(self.lines, key), key)

    def map(self, data: Mapping[str, Any]) -> ChannelMap:
        for key in data:
            if key not in TOP_KEYS:
                raise self.fail(key, f"unknown key; expected one of {', '.join(TOP_KEYS)}")
        table = data.get("channels")
        if not isinstance(table, Mapping) or not table:
            raise self.fail("channels", "a map needs a [channels] table with at least one entry")
        channels = {col: self.channel(col, spec) for col, spec in table.items()}
        return ChannelMap(
            channels=channels,
            align=self.align(data["align"]) if "align" in data else None,
            grid=self.positive("grid", data["grid"]) if "grid" in data else None,
            window=self.window(data["window"]) if "window" in data else None,
            file=self.file,
            lines=dict(self.lines),
        )

    def channel(self, column: str, spec: Any) -> Channel:
        key = f"channels.{column}"
        if isinstance(spec, str):
            spec = {"name": spec}
        if not isinstance(spec, Mapping):
            raise self.fail(key, 'expected { name = "LOGGER_NAME", unit = "UNIT" }')
        for k in spec:
            if k not in CHANNEL_KEYS:
                raise self.fail(key, f"unknown key '{k}'; expected name and unit")
        name, unit = spec.get("name"), spec.get("unit")
        if not isinstance(name, str) or not name.strip():
            raise self.fail(key, "needs name = the logger's channel name (a string)")
        if unit is not None and not isinstance(unit, str):
            raise self.fail(key, f"unit must be a string, got {unit!r}")
        return Channel(column, name, unit, self.lines.get(key))

    def align(self, spec: Any) -> Align:
        if not isinstance(spec, Mapping):
            raise self.fail("align", "expected a table [align]")
        for k in spec:
            if k not in ALIGN_KEYS:
                raise self.fail(f"align.{k}", f"unknown key; expected {', '.join(ALIGN_KEYS)}")
        line = self.lines.get("align")
        if "offset" in spec:
            if "channel" in spec or "threshold" in spec:
                raise self.fail("align.offset", "give either offset or channel and threshold")
            return Align(offset=self.number("align.offset", spec["offset"]), line=line)
        channel = spec.get("channel")
        if not isinstance(channel, str) or "threshold" not in spec:
            raise self.fail("align", "needs channel = COLUMN and threshold = VALUE, or offset")
        band = self.positive("align.band", spec["band"]) if "band" in spec else None
        return Align(channel, self.number("align.threshold", spec["threshold"]), band, line=line)

    def window(self, value: Any) -> tuple[float, float]:
        if not isinstance(value, list) or len(value) != 2:
            raise self.fail("window", f"expected [start, stop] in s, got {value!r}")
        start, stop = (self.number("window", v) for v in value)
        if not stop > start:
            raise self.fail("window", f"stop {stop:g} s must be after start {start:g} s")
        return start, stop

    def number(self, key: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"expected a number, got {value!r}")
        if not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {value!r}")
        return float(value)

    def positive(self, key: str, value: Any) -> float:
        x = self.number(key, value)
        if x <= 0.0:
            raise self.fail(key, f"must be > 0, got {value!r}")
        return x
