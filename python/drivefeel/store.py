"""The sweep result store: one folder per sweep, written so that a kill at any moment loses no
finished case and leaves no half-written file (docs/sweeps.md, "The store").

    OUT/sweep.json            store version, drivefeel version, the normalised spec, spec_hash
    OUT/cases/<key>.parquet   the kept columns of one ok case (units and case in the metadata)
    OUT/cases/<key>.json      the case's row, written last: it exists only for a finished case
    OUT/cases.parquet         the table of all finished cases, rebuilt from the rows

Every file is written to `<name>.tmp-<pid>`, flushed to disk and renamed into place
(`os.replace`), so a reader sees the old file or the new one, never a part. `open_sweep(OUT)`
reads a store back: the table as a pandas DataFrame and each case's series on demand.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from drivefeel._core import ModelError

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa

STORE_VERSION = 1
HEADER = "sweep.json"
CASES = "cases"
TABLE = "cases.parquet"
#: Parquet schema metadata keys.
META_UNITS = "drivefeel.units"
META_CASE = "drivefeel.case"
META_COLUMNS = "drivefeel.columns"
#: Row keys in table order after the parameters and metrics.
ROW_TAIL = ("status", "error", "wall_time", "finished_at")
KEY_CHARS = 20


class StoreError(ModelError):
    """A store that cannot be used: another sweep's, not a store, unreadable. One line."""


# Hashes -------------------------------------------------------------------------------------


def canonical_json(data: Any) -> str:
    """JSON with sorted keys and no spaces: the same data always gives the same text."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def spec_hash(spec: Mapping[str, Any], texts: Sequence[str]) -> str:
    """The identity of a sweep: its normalised spec and the texts of its model files."""
    return sha256(canonical_json({"spec": spec, "texts": list(texts)}))


def case_key(texts: Sequence[str], overrides: Mapping[str, Any], version: str) -> str:
    """The key of one case: the model files' texts, its overrides (base and swept, sorted by
    path) and the drivefeel version; the first 20 hex digits of their sha256."""
    items = sorted(overrides.items())
    return sha256(canonical_json({"texts": list(texts), "overrides": items, "v": version}))[
        :KEY_CHARS
    ]


# Atomic writes ------------------------------------------------------------------------------


def tmp_name(path: Path) -> Path:
    return path.with_name(f"{path.name}.tmp-{os.getpid()}")


def publish(path: Path, write: Callable[[Path], object]) -> None:
    """Write `path` through `<name>.tmp-<pid>`: write, fsync, rename into place."""
    tmp = tmp_name(path)
    try:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_json(path: Path, data: Any) -> None:
    """`data` as JSON (NaN and infinities as null), atomically."""
    text = json.dumps(finite(data), indent=1, allow_nan=False) + "\n"
    publish(path, lambda p: p.write_text(text, encoding="utf-8"))


def finite(x: Any) -> Any:
    """JSON has no NaN: non-finite floats become None, recursively."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [finite(v) for v in x]
    return x


def remove_stale(out: Path) -> int:
    """Remove the `*.tmp-*` files a killed writer left in OUT and OUT/cases; their count."""
    n = 0
    for folder in (out, out / CASES):
        if folder.is_dir():
            for p in folder.glob("*.tmp-*"):
                p.unlink(missing_ok=True)
                n += 1
    return n


# Writing one case ---------------------------------------------------------------------------


def write_series(
    path: Path,
    columns: Mapping[str, Any],
    units: Mapping[str, str],
    case: Mapping[str, Any],
) -> None:
    """One case's kept columns (float64, in the given order, "time" first) as Parquet, with
    `drivefeel.units` and `drivefeel.case` in the schema metadata and each column's unit in
    its field metadata (the table of `Result.to_parquet`, `result_files.arrow_table`, without
    its integer columns), atomically."""
    import pyarrow.parquet as pq

    from drivefeel.result_files import arrow_table

    meta = {META_CASE: json.dumps(finite(dict(case)))}
    table = arrow_table(columns, units, meta, integers=False)
    publish(path, lambda p: pq.write_table(table, p, compression="zstd", use_dictionary=False))


def series_path(out: Path, key: str) -> Path:
    return out / CASES / f"{key}.parquet"


def row_path(out: Path, key: str) -> Path:
    return out / CASES / f"{key}.json"


# The header ---------------------------------------------------------------------------------


def read_header(out: Path) -> dict[str, Any] | None:
    """OUT/sweep.json, or None when OUT holds none."""
    p = out / HEADER
    if not p.is_file():
        return None
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise StoreError(f"{p}: store error: cannot read the sweep header: {e}") from None
    if not isinstance(data, dict) or data.get("store_version") != STORE_VERSION:
        raise StoreError(f"{p}: store error: not a drivefeel sweep store of version 1")
    return data


def open_for_writing(out: Path, header: Mapping[str, Any], resume: bool) -> bool:
    """Make OUT ready for this sweep; True when it already held this sweep (a resume).

    An absent or empty OUT gets a new store. A store of the same sweep (same spec_hash) is
    continued: its finished cases stay, stale temporary files are removed. Anything else is
    refused: another sweep's store, or a folder with other files. `resume` only insists that
    there be a store to continue.
    """
    if out.exists() and not out.is_dir():
        raise StoreError(f"{out}: store error: exists and is not a directory")
    old = read_header(out)
    if old is None:
        if resume and out.is_dir() and any(out.iterdir()):
            raise StoreError(f"{out}: store error: --resume: the folder holds no sweep.json")
        if out.is_dir() and any(p.name != CASES for p in out.iterdir()):
            raise StoreError(
                f"{out}: store error: the folder is not empty and holds no sweep; "
                "choose another output folder"
            )
        (out / CASES).mkdir(parents=True, exist_ok=True)
        remove_stale(out)
        write_json(out / HEADER, header)
        return False
    if old.get("spec_hash") != header["spec_hash"]:
        raise StoreError(
            f"{out}: store error: the folder holds another sweep's store "
            f"({_differs(old.get('spec', {}), header['spec'])}); choose another output "
            "folder (a store is only resumed by the same sweep)"
        )
    (out / CASES).mkdir(exist_ok=True)
    remove_stale(out)
    return True


def _differs(old: Mapping[str, Any], new: Mapping[str, Any]) -> str:
    """What tells two specs apart, for the refusal: the spec keys that differ, else the
    model files' texts."""
    keys = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
    return f"its {', '.join(keys)} differ" if keys else "its model files differ"


# Rows and the table -------------------------------------------------------------------------


def read_rows(out: Path) -> dict[str, dict[str, Any]]:
    """Every finished case's row by key (the row files of OUT/cases)."""
    rows = {}
    for p in sorted((out / CASES).glob("*.json")):
        rows[p.stem] = json.loads(p.read_text(encoding="utf-8"))
    return rows


def build_table(
    rows: Iterable[Mapping[str, Any]],
    params: Sequence[str],
    metrics: Sequence[str],
    units: Mapping[str, str],
) -> pa.Table:
    """The cases table (contract columns, in case order) with its schema metadata."""
    import pyarrow as pa

    rows = sorted(rows, key=lambda r: r["case"])
    stats = sorted({k for r in rows for k in (r.get("stats") or {})})
    cols: dict[str, pa.Array] = {
        "case": pa.array([r["case"] for r in rows], pa.int64()),
        "key": pa.array([r["key"] for r in rows], pa.string()),
    }
    for p in params:
        cols[p] = _param_array([r["params"].get(p) for r in rows])
    for m in metrics:
        cols[m] = _floats([r["metrics"].get(m) for r in rows])
    cols["status"] = pa.array([r["status"] for r in rows], pa.string())
    cols["error"] = pa.array([r.get("error") for r in rows], pa.string())
    cols["wall_time"] = _floats([r.get("wall_time") for r in rows])
    cols["finished_at"] = _floats([r.get("finished_at") for r in rows])
    for s in stats:
        cols[f"stats.{s}"] = _floats([(r.get("stats") or {}).get(s) for r in rows])
    meta = {
        META_UNITS: json.dumps({k: v for k, v in units.items() if k in cols}),
        META_COLUMNS: json.dumps({"params": list(params), "metrics": list(metrics)}),
    }
    return pa.table(cols).replace_schema_metadata(meta)


def _floats(values: Sequence[Any]) -> pa.Array:
    import pyarrow as pa

    return pa.array([math.nan if v is None else float(v) for v in values], pa.float64())


def _param_array(values: Sequence[Any]) -> pa.Array:
    """A parameter column: float64, or string when the values are strings."""
    import pyarrow as pa

    if any(isinstance(v, str) for v in values):
        return pa.array([None if v is None else str(v) for v in values], pa.string())
    return _floats(values)


def write_table(out: Path, table: pa.Table) -> None:
    """OUT/cases.parquet, atomically."""
    import pyarrow.parquet as pq

    publish(out / TABLE, lambda p: pq.write_table(table, p))


def table_units(out: Path, header: Mapping[str, Any], rows: Iterable[Mapping[str, Any]]) -> dict:
    """Units of the table's columns: the parameters' and metrics' from the header, a column
    reduction's (`max:chassis.a`) from the series metadata of one ok case."""
    units = dict(header.get("units", {}))
    reductions = [m for m in header["spec"]["metrics"] if ":" in m]
    if reductions:
        col_units = _series_units(out, rows)
        for m in reductions:
            unit = col_units.get(m.split(":", 1)[1])
            if unit:
                units[m] = unit
    units["wall_time"] = "s"
    units["finished_at"] = "s"
    return units


def _series_units(out: Path, rows: Iterable[Mapping[str, Any]]) -> dict[str, str]:
    import pyarrow.parquet as pq

    for r in rows:
        p = series_path(out, r["key"])
        if r["status"] == "ok" and p.is_file():
            meta = pq.read_schema(p).metadata or {}
            return dict(json.loads(meta.get(META_UNITS.encode(), b"{}")))
    return {}


def rebuild_table(out: Path, header: Mapping[str, Any], rows: Sequence[Mapping[str, Any]]) -> None:
    """Rewrite OUT/cases.parquet from `rows` (atomically)."""
    spec = header["spec"]
    params = list(spec["parameters"])
    table = build_table(rows, params, spec["metrics"], table_units(out, header, rows))
    write_table(out, table)


# Reading a store ----------------------------------------------------------------------------


class Sweep:
    """A sweep's store, read back (`drivefeel.open_sweep`): the cases table, the names of its
    parameters and metrics, units, the spec, and each case's series on demand."""

    def __init__(self, path: Path, header: Mapping[str, Any]) -> None:
        self.path = path
        self.header = dict(header)
        self.spec: dict[str, Any] = dict(header["spec"])
        self.params: list[str] = list(self.spec["parameters"])
        self.metrics: list[str] = list(self.spec["metrics"])
        self._cases: pd.DataFrame | None = None
        self._units: dict[str, str] | None = None
        #: What the `drivefeel.sweep` call that returned this object ran (None when opened).
        self.run: Any = None

    @property
    def cases(self) -> pd.DataFrame:
        """One row per finished case (cases.parquet; rebuilt from the row files when that is
        missing or older than the newest row file), sorted by case."""
        if self._cases is None:
            self._cases, self._units = self._read_table()
        return self._cases

    @property
    def units(self) -> dict[str, str]:
        """Column -> unit of the cases table (parameters, metrics, wall times)."""
        if self._units is None:
            self._cases, self._units = self._read_table()
        return dict(self._units)

    def _read_table(self) -> tuple[pd.DataFrame, dict[str, str]]:
        import pyarrow.parquet as pq

        table_file = self.path / TABLE
        newest = max((p.stat().st_mtime for p in (self.path / CASES).glob("*.json")), default=0.0)
        if table_file.is_file() and table_file.stat().st_mtime >= newest:
            table = pq.read_table(table_file)
        else:
            rows = list(read_rows(self.path).values())
            units = table_units(self.path, self.header, rows)
            table = build_table(rows, self.params, self.metrics, units)
        meta = table.schema.metadata or {}
        units = json.loads(meta.get(META_UNITS.encode(), b"{}"))
        return table.to_pandas().reset_index(drop=True), units

    def key(self, case: int | str) -> str:
        """The key of a case given by its number (the design row) or its key."""
        if isinstance(case, str):
            return case
        hit = self.cases.loc[self.cases["case"] == int(case), "key"]
        if hit.empty:
            raise KeyError(f"{self.path}: no finished case {case}")
        return str(hit.iloc[0])

    def series(self, case: int | str) -> pd.DataFrame:
        """The kept columns of one ok case (its Parquet file, read now), "time" first; the
        units and the case's params and events are in `df.attrs`."""
        import pyarrow.parquet as pq

        p = series_path(self.path, self.key(case))
        if not p.is_file():
            raise KeyError(f"{p}: no series for case {case!r} (failed or not finished)")
        table = pq.read_table(p)
        meta = table.schema.metadata or {}
        df = table.to_pandas()
        df.attrs["units"] = json.loads(meta.get(META_UNITS.encode(), b"{}"))
        df.attrs["case"] = json.loads(meta.get(META_CASE.encode(), b"{}"))
        return df

    def __len__(self) -> int:
        return len(self.cases)

    def _repr_html_(self) -> str:
        """Jupyter's view: counts and the first rows of the table (`drivefeel.reprs`)."""
        from drivefeel.reprs import sweep_html

        return sweep_html(self)

    def __repr__(self) -> str:
        c = self.cases
        ok = int((c["status"] == "ok").sum()) if len(c) else 0
        return (
            f"<drivefeel.Sweep {str(self.path)!r}: {len(c)} cases ({ok} ok), "
            f"{len(self.params)} parameters, {len(self.metrics)} metrics>"
        )


def open_sweep(path: str | os.PathLike[str]) -> Sweep:
    """Open the store a sweep wrote into `path`. Raises `StoreError` (a `drivefeel.ModelError`)
    when the folder holds no sweep."""
    out = Path(path)
    header = read_header(out)
    if header is None:
        raise StoreError(f"{out}: store error: no sweep.json: not a sweep store")
    return Sweep(out, header)
