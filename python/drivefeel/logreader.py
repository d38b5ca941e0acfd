"""Logger files as raw channels: MDF4 through asammdf, CSV through pandas. Each mapped
channel comes back with its own time axis (s), its values and the file's unit for it (None:
the file has none), checked: present (else the nearest names), at least two samples, strictly
increasing time, finite values. Conversion and resampling: `drivefeel.measured`."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import numpy.typing as npt

from drivefeel import unitconv
from drivefeel.channelmap import Channel, ChannelMap, MeasurementError, measurement_error
from drivefeel.errors import nearest

Array = npt.NDArray[np.float64]
Raw = dict[str, tuple[Array, Array, str | None]]  # column -> (time s, values, file unit)
MDF_SUFFIXES = (".mf4", ".mdf", ".mf3", ".dat")
CSV_SUFFIXES = (".csv", ".txt")


def read_raw(path: Path, cmap: ChannelMap) -> Raw:
    """The map's channels of the logger file `path`, by its suffix (MDF4 or CSV)."""
    if not path.is_file():
        raise measurement_error(path, "no such measurement file")
    suffix = path.suffix.lower()
    if suffix in MDF_SUFFIXES:
        raw = _read_mdf(path, cmap)
    elif suffix in CSV_SUFFIXES:
        raw = _read_csv(path, cmap)
    else:
        raise measurement_error(path, f"unknown measurement format '{suffix}' (.mf4, .mdf, .csv)")
    for col, (t, y, _) in raw.items():
        _check_time(path, cmap.channels[col], t, y)
    return raw


def _missing(path: Path, cmap: ChannelMap, ch: Channel, names: list[str]) -> MeasurementError:
    hint = nearest(ch.name, names, n=3, cutoff=0.4)
    return measurement_error(
        cmap.file or path,
        f"{path} has no channel '{ch.name}' (for '{ch.column}'){hint}",
        ch.line,
        f"channels.{ch.column}",
    )


def _read_mdf(path: Path, cmap: ChannelMap) -> Raw:
    try:
        from asammdf import MDF
    except ImportError as e:  # pragma: no cover - asammdf is a dependency
        raise measurement_error(path, "reading MDF4 needs asammdf: pip install asammdf") from e
    try:
        mdf = MDF(path)
    except Exception as e:  # asammdf raises many kinds for a file that is no MDF
        raise measurement_error(path, f"not a readable MDF file: {e}") from None
    with mdf:
        where = {}
        for col, ch in cmap.channels.items():
            found = mdf.channels_db.get(ch.name)
            if not found:
                raise _missing(path, cmap, ch, list(mdf.channels_db))
            where[col] = (ch.name, *found[0])
        # one select reads each data group once (get() would read a group per channel)
        sigs = mdf.select(list(where.values()))
        out: Raw = {}
        for col, sig in zip(where, sigs, strict=True):
            out[col] = (
                np.asarray(sig.timestamps, np.float64),
                np.asarray(sig.samples, np.float64),
                str(sig.unit) if sig.unit else None,
            )
    return out


_SUFFIX = re.compile(r"^(?P<name>.*?)\s*\[(?P<unit>[^\]]*)\]\s*$")


def _read_csv(path: Path, cmap: ChannelMap) -> Raw:
    import pandas as pd

    try:
        df = pd.read_csv(path)
    except Exception as e:  # pandas' parser errors vary
        raise measurement_error(path, f"not a readable CSV file: {e}") from None
    heads = {}
    for h in df.columns:
        m = _SUFFIX.match(str(h))
        heads[str(m.group("name") if m else h).strip()] = (h, m.group("unit") if m else None)
    time_name = next((n for n in heads if n.lower() == "time"), next(iter(heads)))
    t_head, t_unit = heads.pop(time_name)
    try:
        t = unitconv.convert(pd.to_numeric(df[t_head]).to_numpy(), t_unit or "s", "s")
    except (ValueError, unitconv.UnitError) as e:
        raise measurement_error(path, f"time column '{t_head}': {e}") from None
    out: Raw = {}
    for col, ch in cmap.channels.items():
        if ch.name not in heads:
            raise _missing(path, cmap, ch, list(heads))
        head, unit = heads[ch.name]
        y = pd.to_numeric(df[head], errors="coerce").to_numpy(np.float64)
        keep = np.isfinite(y) & np.isfinite(t)  # blank cells: a slower channel's gaps
        out[col] = (t[keep], y[keep], unit)
    return out


def _check_time(path: Path, ch: Channel, t: Array, y: Array) -> None:
    if t.size < 2:
        raise measurement_error(path, f"channel '{ch.name}' has {t.size} samples; need 2")
    bad = np.nonzero(~(np.diff(t) > 0.0))[0]
    if bad.size:
        i = int(bad[0])
        raise measurement_error(
            path,
            f"channel '{ch.name}': time is not increasing at sample {i + 1} "
            f"({t[i]:.6g} s then {t[i + 1]:.6g} s)",
        )
    if not np.all(np.isfinite(y)):
        raise measurement_error(path, f"channel '{ch.name}' holds NaN or infinite values")
