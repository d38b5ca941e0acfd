"""Result files for the rest of the tool chain (docs/results.md): Parquet (pandas, Spark), ASAM
MDF4 (measurement viewers, asammdf) and the Modelica result `.mat` in Dymola's `dsres` layout
(OMEdit, DyMat, ModelicaRes), each with the unit of every column in the file's own metadata; and
`read_mat`, a reader of that `.mat` layout.

All three keep every row, both sides of every event at their repeated time included, and every
value to the bit. A column without a unit whose values are all whole numbers (a friction mode, a
gear number, a phase code) is an integer column in Parquet and MDF4 (`integer_dtype`).
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from drivefeel import _core
from drivefeel._core import ModelError
from drivefeel.store import META_UNITS

if TYPE_CHECKING:
    import pyarrow as pa

    from drivefeel.result import Result

Column = npt.NDArray[np.float64]

#: `drivefeel run --results` format names and the file each writes.
FILES = {
    "csv": "result.csv",
    "parquet": "result.parquet",
    "mf4": "result.mf4",
    "mat": "result.mat",
}
#: Parquet field metadata key of a column's unit (beside the schema's `drivefeel.units`).
FIELD_UNIT = "unit"
#: Parquet schema metadata keys of the event list and of where the result came from.
META_EVENTS = "drivefeel.events"
META_RESULT = "drivefeel.result"
#: Dymola's `Aclass`: a trajectory file of version 1.1, matrices stored transposed.
ACLASS = ("Atrajectory", "1.1", "", "binTrans")
MAT_TIME_DESCRIPTION = "Time in [s]"
MDF_VERSION = "4.10"
#: MDF4 block compression: transposition + deflate (valid from MDF 4.10; lossless).
MDF_COMPRESSION = 2


class ResultFileError(ModelError):
    """A result file that cannot be read as the layout it claims (one line, naming the file)."""


# Integer columns ----------------------------------------------------------------------------


def integer_dtype(values: Column, unit: str) -> np.dtype[Any] | None:
    """The integer type a column is stored as in Parquet and MDF4, or None for float64: a
    column without a unit ("") whose values are all whole numbers, no -0.0 among them, is int8
    when they fit in [-128, 127], else int32 when they fit in int32. Read back as float64 it
    gives the same bits."""
    if unit != "" or values.size == 0:
        return None
    if not np.all(np.isfinite(values)) or not np.all(values == np.round(values)):
        return None
    if np.any(np.signbit(values) & (values == 0.0)):
        return None
    lo, hi = float(values.min()), float(values.max())
    for dtype in (np.int8, np.int32):
        info = np.iinfo(dtype)
        if info.min <= lo and hi <= info.max:
            return np.dtype(dtype)
    return None


def stored(values: Column, unit: str, integers: bool = True) -> npt.NDArray[Any]:
    """The column as written: converted to its integer type (`integer_dtype`) when `integers`,
    else float64 as it is."""
    dtype = integer_dtype(values, unit) if integers else None
    return np.asarray(values, dtype=np.float64) if dtype is None else values.astype(dtype)


# Parquet ------------------------------------------------------------------------------------


def arrow_table(
    columns: Mapping[str, npt.ArrayLike],
    units: Mapping[str, str],
    metadata: Mapping[str, str] | None = None,
    integers: bool = True,
) -> pa.Table:
    """Columns as an Arrow table, in the given order, with their units twice: each field's
    metadata `unit`, and the schema metadata `drivefeel.units` (JSON {column: unit}, the key
    the sweep store uses, `store.META_UNITS`); a column missing from `units` gets neither.
    Float64, or integers by `integer_dtype` when `integers`. `metadata` adds schema keys."""
    import pyarrow as pa

    fields, arrays = [], []
    for name, raw in columns.items():
        values = np.asarray(raw, dtype=np.float64)
        unit = units.get(name)
        data = stored(values, unit, integers) if unit is not None else values
        array = pa.array(data)
        meta = {FIELD_UNIT: unit} if unit is not None else None
        fields.append(pa.field(name, array.type, metadata=meta))
        arrays.append(array)
    known = {k: units[k] for k in columns if k in units}
    schema = pa.schema(fields, metadata={META_UNITS: json.dumps(known), **(metadata or {})})
    return pa.Table.from_arrays(arrays, schema=schema)


def write_parquet(result: Result, path: str | os.PathLike[str]) -> Path:
    """The result as Parquet (zstd): one column per result column, "time" first, units in
    the field and schema metadata (`arrow_table`), the event list in `drivefeel.events` (JSON
    [{time, kind, description}]) and the model in `drivefeel.result` (JSON {model, file,
    drivefeel_version})."""
    import pyarrow.parquet as pq

    meta = {META_EVENTS: json.dumps(result.events), META_RESULT: json.dumps(_origin(result))}
    table = arrow_table(result.columns, result.units, meta)
    p = Path(path)
    pq.write_table(table, p, compression="zstd", use_dictionary=False)
    return p


def _origin(result: Result) -> dict[str, Any]:
    return {
        "model": result.model_name,
        "file": result.file,
        "drivefeel_version": _core.__version__,
    }


# MDF4 ---------------------------------------------------------------------------------------


def write_mdf(result: Result, path: str | os.PathLike[str]) -> Path:
    """The result as ASAM MDF 4.10 (asammdf): one channel group whose master channel is
    `time` (s, non-decreasing: it repeats at events), one channel per column with its unit,
    integer channels by `integer_dtype`; every event an MDF4 event block (a bookmark at its
    time: name = kind, comment = description). Blocks are compressed (transposed deflate)."""
    from asammdf import MDF, Signal

    t = result.time
    units = result.units
    signals = [
        Signal(stored(result[n], units[n]), t, name=n, unit=units[n])
        for n in result.names
        if n != "time"
    ]
    mdf = MDF(version=MDF_VERSION)
    try:
        mdf.header.comment = _mdf_comment(result)
        mdf.append(signals, comment=result.model_name or "drivefeel result", common_timebase=True)
        mdf.events.extend(_mdf_event(e) for e in result.events)
        p = Path(path)
        with p.open("wb") as f:  # a file object: asammdf would force the suffix .mf4
            mdf.save(f, overwrite=True, compression=MDF_COMPRESSION)
    finally:
        mdf.close()
    return p


def _mdf_comment(result: Result) -> str:
    origin = _origin(result)
    text = f"drivefeel {origin['drivefeel_version']}: {origin['model'] or 'result'}"
    if origin["file"]:
        text += f" ({origin['file']})"
    return f"<HDcomment><TX>{_xml_text(text)}</TX></HDcomment>"


def _xml_text(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def _mdf_event(event: Mapping[str, Any]) -> Any:
    """One event as an MDF4 EVBLOCK: a point bookmark synchronised in seconds, its time the
    sync factor (times a base of 1, so the float64 is kept exactly)."""
    from asammdf.blocks import v4_constants as v4c
    from asammdf.blocks.v4_blocks import EventBlock

    block = EventBlock(
        event_type=v4c.EVENT_TYPE_MARKER,
        sync_type=v4c.EVENT_SYNC_TYPE_S,
        range_type=v4c.EVENT_RANGE_TYPE_POINT,
        cause=v4c.EVENT_CAUSE_TOOL,
        sync_base=1,
        sync_factor=float(event["time"]),
    )
    block.name = str(event["kind"])
    block.comment = str(event["description"])
    return block


# Modelica .mat (Dymola dsres) ---------------------------------------------------------------


def write_mat(result: Result, path: str | os.PathLike[str]) -> Path:
    """The result as a Modelica result file in Dymola's `dsres` layout (MATLAB v4, binTrans):
    `Aclass`, `name` and `description` (char matrices, one name per column), `dataInfo`
    (int32, 4 x n), `data_1` (the columns that are constant over the run, time first, each
    by its start and stop value) and `data_2` (the trajectories, time first,
    every row). Each description is "[unit]" ("" without a unit; time "Time in [s]")."""
    from scipy.io import savemat

    names = result.names
    units = result.units
    t = result.time
    constant = [n for n in names[1:] if _is_constant(result[n])]
    varying = [n for n in names[1:] if n not in set(constant)]
    info = np.zeros((4, len(names)), dtype=np.int32)
    info[:, 0] = (0, 1, 0, -1)  # time: the abscissa of every data matrix
    where = {n: (1, k + 2, 0, 0) for k, n in enumerate(constant)}
    where |= {n: (2, k + 2, 0, -1) for k, n in enumerate(varying)}
    for i, n in enumerate(names[1:], start=1):
        info[:, i] = where[n]
    ends = [0, -1]
    data_1 = np.array([t[ends]] + [result[n][ends] for n in constant], dtype=np.float64)
    data_2 = np.array([t] + [result[n] for n in varying], dtype=np.float64)
    matrices = {
        "Aclass": char_matrix(ACLASS),
        "name": _transposed(char_matrix(names)),
        "description": _transposed(char_matrix([_mat_description(n, units[n]) for n in names])),
        "dataInfo": info,
        "data_1": data_1,
        "data_2": data_2,
    }
    p = Path(path)
    with p.open("wb") as f:  # a file object: savemat would append .mat to the name
        savemat(f, matrices, format="4")
    return p


def _transposed(chars: npt.NDArray[np.str_]) -> npt.NDArray[np.str_]:
    """A char matrix transposed into a C-ordered copy: scipy's v4 writer reads a char array's
    buffer in memory order whatever its strides, so a transposed view would be scrambled."""
    return np.ascontiguousarray(chars.T)


def _is_constant(values: Column) -> bool:
    """True when every value has the bits of the first (so data_1 keeps it exactly)."""
    bits = np.ascontiguousarray(values, dtype=np.float64).view(np.uint64)
    return bool(bits.size) and bool(np.all(bits == bits[0]))


def _mat_description(name: str, unit: str) -> str:
    if name == "time":
        return MAT_TIME_DESCRIPTION
    return f"[{unit}]" if unit else ""


def char_matrix(rows: Sequence[str]) -> npt.NDArray[np.str_]:
    """Strings as a MATLAB char matrix, one per row, padded with blanks (at least 1 wide)."""
    width = max([1, *(len(r) for r in rows)])
    return np.array([list(r.ljust(width)) for r in rows], dtype="U1").reshape(len(rows), width)


class Trajectories(dict[str, Column]):
    """What `read_mat` returns: column name -> float64 array (every row, "time" first), with
    `units` (from the descriptions' trailing "[unit]", "" without one) and `descriptions`."""

    units: dict[str, str]
    descriptions: dict[str, str]


def read_mat(path: str | os.PathLike[str]) -> Trajectories:
    """Read a Modelica result file in the `dsres` layout (binTrans or binNormal, as Dymola,
    OpenModelica and `write_mat` write it): every variable as a float64 array over the
    trajectory's times, a `data_1` constant repeated on every row, the sign of `dataInfo`'s
    column index applied. Raises `ResultFileError` for a file that is not such a result."""
    p = Path(path)
    m = _loadmat(p)
    layout = _layout(p, m)
    names, descriptions, info = _directory(p, m, layout)
    out = Trajectories()
    out.units, out.descriptions = {}, {}
    data_2 = np.asarray(m["data_2"] if layout == "binTrans" else m["data_2"].T, np.float64)
    raw_1 = m.get("data_1", np.zeros((0, 2) if layout == "binTrans" else (2, 0)))
    data_1 = np.asarray(raw_1 if layout == "binTrans" else raw_1.T, np.float64)
    time = np.ascontiguousarray(data_2[0])
    for name, desc, (block, col) in zip(names, descriptions, info, strict=True):
        if block == 0:
            values = time
        elif block == 1:
            values = _constant_column(p, name, data_1, col, time)
        elif block == 2:
            values = _column(p, name, data_2, col)
        else:
            raise ResultFileError(f"{p}: .mat error: {name!r}: no data matrix data_{block}")
        out[name] = values
        out.descriptions[name] = desc
        out.units[name] = _unit_of(desc)
    return out


def _loadmat(p: Path) -> dict[str, Any]:
    from scipy.io import loadmat
    from scipy.io.matlab import MatReadError

    try:
        m = loadmat(p, chars_as_strings=False)
    except (OSError, ValueError, TypeError, MatReadError) as e:
        raise ResultFileError(f"{p}: .mat error: cannot read it as a MATLAB file: {e}") from None
    missing = [k for k in ("Aclass", "name", "description", "dataInfo", "data_2") if k not in m]
    if missing:
        raise ResultFileError(f"{p}: .mat error: not a Modelica result: no {', '.join(missing)}")
    return m


def _layout(p: Path, m: Mapping[str, Any]) -> str:
    aclass = _rows(m["Aclass"])
    if len(aclass) < 4 or aclass[0] != "Atrajectory" or aclass[3] not in ("binTrans", "binNormal"):
        raise ResultFileError(
            f"{p}: .mat error: Aclass {aclass!r} is not an Atrajectory in binTrans or binNormal"
        )
    return aclass[3]


def _directory(
    p: Path, m: Mapping[str, Any], layout: str
) -> tuple[list[str], list[str], list[tuple[int, int]]]:
    """Names, descriptions and (data matrix, signed column) of every variable."""
    trans = layout == "binTrans"
    names = _rows(m["name"].T if trans else m["name"])
    descriptions = _rows(m["description"].T if trans else m["description"])
    info = np.asarray(m["dataInfo"] if trans else m["dataInfo"].T)
    if info.shape[0] < 2 or info.shape[1] != len(names) or len(descriptions) != len(names):
        raise ResultFileError(
            f"{p}: .mat error: {len(names)} names, {len(descriptions)} descriptions and "
            f"dataInfo of shape {info.shape} do not match"
        )
    return names, descriptions, [(int(b), int(c)) for b, c in zip(info[0], info[1], strict=True)]


def _rows(chars: npt.NDArray[Any]) -> list[str]:
    """A char matrix's rows as strings, trailing blanks (and NULs) removed."""
    return ["".join(row).rstrip(" \x00") for row in np.atleast_2d(chars)]


def _column(p: Path, name: str, data: Column, col: int) -> Column:
    k = abs(col) - 1
    if not 0 <= k < data.shape[0]:
        raise ResultFileError(f"{p}: .mat error: {name!r}: column {col} is outside its matrix")
    values = np.ascontiguousarray(data[k])
    return -values if col < 0 else values


def _constant_column(p: Path, name: str, data_1: Column, col: int, time: Column) -> Column:
    """A data_1 variable on the trajectory's times: its start value held when start and stop
    agree (Dymola's parameters), else linear between them."""
    ends = _column(p, name, data_1, col)
    if np.array_equal(ends[:1], ends[-1:], equal_nan=True) or time.size < 2:
        return np.full(time.shape, ends[0])
    return np.interp(time, [time[0], time[-1]], ends)


_UNIT = re.compile(r"\[([^\[\]]*)\]\s*$")


def _unit_of(description: str) -> str:
    """The unit in a description's trailing "[unit]" (Dymola's "[unit|displayUnit]": unit)."""
    hit = _UNIT.search(description)
    return hit.group(1).split("|", 1)[0].strip() if hit else ""
