"""What a simulation returns: NumPy columns, solver statistics, energy audit and events."""

from __future__ import annotations

import difflib
import os
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from drivefeel import _core

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

    from drivefeel.metrics import MetricsConfig

Column = npt.NDArray[np.float64]


class Result(Mapping[str, Column]):
    """The result of one run: a read-only mapping from column name to a 1-D float64 NumPy array.

    Columns are named `<element>.<quantity>` (for example `J1.w`, `clutch1.tau`), "time" first.
    Rows hold the output grid plus both sides of every event, so `time` may repeat at events.
    The arrays are the buffers the simulator filled, handed over without a copy. Each column
    has a unit (`units`, `unit(name)`; docs/model-format.md, "Units of the outputs").
    """

    __slots__ = (
        "_columns",
        "_energy",
        "_events",
        "_file",
        "_metrics_config",
        "_model_name",
        "_names",
        "_stats",
        "_units",
        "_warnings",
    )

    def __init__(
        self,
        raw: Mapping[str, Any],
        model_name: str | None = None,
        file: str | None = None,
        metrics_config: MetricsConfig | None = None,
    ) -> None:
        self._names: tuple[str, ...] = tuple(raw["names"])
        columns: Mapping[str, Column] = raw["columns"]
        self._columns: dict[str, Column] = {n: columns[n] for n in self._names}
        self._units: dict[str, str] = _units(self._names, raw.get("units"))
        self._stats: dict[str, int | float] = {
            k: _count_or_float(v) for k, v in raw["stats"].items()
        }
        self._energy: dict[str, float] = dict(raw["energy"])
        self._events: list[dict[str, Any]] = [dict(e) for e in raw["events"]]
        self._warnings: list[str] = list(raw.get("warnings", []))
        self._model_name = model_name
        self._file = file
        self._metrics_config = metrics_config

    # Mapping interface ---------------------------------------------------------------------

    def __getitem__(self, name: str) -> Column:
        try:
            return self._columns[name]
        except KeyError:
            raise self._no_column(name) from None

    def _no_column(self, name: str) -> KeyError:
        """The error for a column the result does not have, naming the nearest ones."""
        close = difflib.get_close_matches(name, self._names, n=3, cutoff=0.6)
        hint = f"; did you mean {', '.join(map(repr, close))}?" if close else ""
        return KeyError(f"no result column {name!r}{hint}")

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __contains__(self, name: object) -> bool:
        return name in self._columns

    # Data ------------------------------------------------------------------------------------

    @property
    def names(self) -> list[str]:
        """Column names, "time" first."""
        return list(self._names)

    @property
    def time(self) -> Column:
        """The time column (s)."""
        return self._columns["time"]

    @property
    def units(self) -> dict[str, str]:
        """The unit of every column, in result order: plain ASCII SI units (`rad/s`, `N m`,
        `m/s^2`, `1` for a ratio or factor), `s` for `time`, and "" where a column has no unit
        (a mode, a gear number, a phase code) or its unit is not known (a signal; a result
        built without units). For the writers of file formats that keep units; the CSV
        header holds the names only."""
        return dict(self._units)

    def unit(self, name: str) -> str:
        """The unit of column `name` (see `units`); a KeyError, with the nearest names, for a
        column the result does not have."""
        try:
            return self._units[name]
        except KeyError:
            raise self._no_column(name) from None

    @property
    def rows(self) -> int:
        """Number of rows (output points, both sides of every event included)."""
        return len(self._columns["time"])

    @property
    def columns(self) -> dict[str, Column]:
        """All columns by name, in result order (a new dict of the same arrays)."""
        return dict(self._columns)

    @property
    def stats(self) -> dict[str, int | float]:
        """Solver statistics (steps, error test failures, Jacobians, events, ...)."""
        return dict(self._stats)

    @property
    def energy(self) -> dict[str, float]:
        """Energy audit of the run (J), including the balance residual."""
        return dict(self._energy)

    @property
    def events(self) -> list[dict[str, Any]]:
        """Event log: dicts with `time`, `kind` ("initial", "time" or "state") and
        `description`."""
        return [dict(e) for e in self._events]

    @property
    def warnings(self) -> list[str]:
        """What makes the result doubtful without failing the run, one sentence each (an
        energy audit whose relative residual exceeds 1e-3). Empty for a sound run."""
        return list(self._warnings)

    @property
    def metrics_config(self) -> MetricsConfig | None:
        """The `[metrics]` table of the experiment this result came from (None for a plain
        model file)."""
        return self._metrics_config

    def metrics(self, config: MetricsConfig | None = None) -> dict[str, Any]:
        """The driveability metrics of this result (docs/metrics.md), computed as
        `drivefeel run` writes them to metrics.json: with `config`, else the experiment's own
        `[metrics]` table, else the defaults. Needs the experiment's outputs `chassis.a` and
        `chassis.v`."""
        from drivefeel import experiment

        return experiment.compute_metrics(self, config or self._metrics_config)

    @property
    def model_name(self) -> str | None:
        return self._model_name

    @property
    def file(self) -> str | None:
        return self._file

    # Conversions -----------------------------------------------------------------------------

    def to_pandas(self) -> pd.DataFrame:
        """A DataFrame with one column per result column, "time" first. The columns share the
        result's buffers where pandas allows it (no copy). `df.attrs["units"]` holds the
        columns' units (`units`)."""
        import pandas as pd

        df = pd.DataFrame(self._columns, columns=list(self._names), copy=False)
        df.attrs["units"] = dict(self._units)
        return df

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write all columns as CSV: a header of names ("time" first), then one row per output
        point, each number with the fewest digits that read back to the same bits, in the
        layout of Python's `repr` (an exact tie in the last digit may round the other way).
        The core writes it in one streaming pass (no Python object per value)."""
        p = Path(path)
        _core.write_csv(p, list(self._names), [self._columns[n] for n in self._names])
        return p

    def to_parquet(self, path: str | os.PathLike[str]) -> Path:
        """Write all columns as Parquet, every row, with each column's unit in the field and
        schema metadata, mode columns as integers and the events in the schema metadata
        (`drivefeel.result_files.write_parquet`, docs/results.md)."""
        from drivefeel import result_files

        return result_files.write_parquet(self, path)

    def to_mdf(self, path: str | os.PathLike[str]) -> Path:
        """Write all columns as ASAM MDF4 (asammdf): `time` the master channel, each channel
        with its unit, mode columns as integers, the events as MDF4 event blocks
        (`drivefeel.result_files.write_mdf`, docs/results.md)."""
        from drivefeel import result_files

        return result_files.write_mdf(self, path)

    def to_mat(self, path: str | os.PathLike[str]) -> Path:
        """Write all columns as a Modelica result file in Dymola's `dsres` layout (MATLAB v4,
        binTrans), each description "[unit]"; `drivefeel.result_files.read_mat` reads it back
        (`drivefeel.result_files.write_mat`, docs/results.md)."""
        from drivefeel import result_files

        return result_files.write_mat(self, path)

    def plot(
        self,
        path: str | os.PathLike[str] | None = None,
        columns: Sequence[str] | None = None,
    ) -> Figure:
        """Plot columns against time, one subplot per quantity family (speeds `*.w`, torques
        `*.tau`, modes `*.mode`, angles `*.phi*`, ...). `columns` selects the columns (default:
        all). With `path`, the figure is also saved; the format follows the suffix (.png,
        .svg, .pdf). Returns the matplotlib Figure."""
        from drivefeel.plotting import plot_result

        return plot_result(self, path=path, columns=columns)

    def __repr__(self) -> str:
        name = f" {self._model_name!r}" if self._model_name else ""
        return (
            f"<drivefeel.Result{name}: {self.rows} rows x {len(self._names)} columns, "
            f"{len(self._events)} events>"
        )

    def _repr_html_(self) -> str:
        """Jupyter's view: columns, events, energy audit and a small plot (`drivefeel.reprs`)."""
        from drivefeel.reprs import result_html

        return result_html(self)


def _units(names: Sequence[str], units: Sequence[str] | None) -> dict[str, str]:
    """Column -> unit from the core's list (in the order of `names`); a raw dict without one
    (a result built by hand) has no known unit for any column but `time`."""
    if units is None:
        return {n: "s" if n == "time" else "" for n in names}
    if len(units) != len(names):
        raise ValueError(f"{len(units)} units for {len(names)} result columns")
    return {n: str(u) for n, u in zip(names, units, strict=True)}


def _count_or_float(v: float) -> int | float:
    """Solver statistics are counts; the core hands them over as floats."""
    f = float(v)
    return int(f) if f.is_integer() else f
