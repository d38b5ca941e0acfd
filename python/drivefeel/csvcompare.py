"""Re-implementation of the Modelica Association's csv-compare tube test.

The Modelica Association checks the MSL regression results with *CSV Result Compare*
(``modelica-tools/csv-compare``), version 2.0.3, mode ``CsvTreeCompare``, tolerance 2e-3,
algorithm "Rectangle" with the "former base and ratio" tube size.  This module reproduces that
test in numpy:

* A rectangle of half-width ``X = tol * baseX`` (time) and half-height ``Y = tol * baseY``
  (value) is centred on every point of the reference curve, where
  ``baseX = max(t_max - t_min, |t_min|)`` and ``baseY = max(y_max - y_min, |y_min|)``
  (``baseY`` floored at ``nominal``, 1e-12 in v2.0.3; v2.1.0 uses 0.001).
* The rectangle algorithm joins the rectangle corners with straight lines, so the tube is the
  Minkowski sum of the piecewise-linear reference curve with the rectangle.  Its upper and lower
  envelopes at time ``t`` are therefore::

      upper(t) = max{ y_ref(s) : s in [t - X, t + X] } + Y
      lower(t) = min{ y_ref(s) : s in [t - X, t + X] } - Y

  with ``y_ref`` the linear interpolant of the reference (restricted to its time range).
  Duplicated time rows (the left and right limits at an event) are a vertical segment of the
  reference curve: both values are in every window that contains the event time, so a test
  signal may switch anywhere within +-X of the reference event.  Interpolation never crosses
  a duplicated time.
* A test point passes if ``lower(t) <= y <= upper(t)``.  Test points later than
  ``t_end + X`` (or earlier than ``t_start - X``) are not checked, as in csv-compare.

Besides pass/fail, :func:`tube_check` reports how much of the tube is used: for each test point
the *fraction* is the distance of ``y`` beyond the band ``[min, max]`` of reference values in its
time window, divided by ``Y``.  A point on the reference curve (or time-shifted by less than X)
has fraction 0, a point on the tube boundary has fraction 1, a failing point more than 1.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "TubeReport",
    "read_comparison_signals",
    "read_events",
    "read_reference",
    "tube_check",
    "tube_envelopes",
    "tube_size",
]

DEFAULT_TOLERANCE = 2e-3
"""csv-compare's default ``--tolerance``, used by the Modelica Association for the MSL."""

NOMINAL_V203 = 1e-12
"""Floor of ``baseY`` in csv-compare 2.0.3 (2.1.0 and later use a "nominal" 0.001)."""


@dataclass(frozen=True)
class TubeReport:
    """Outcome of one :func:`tube_check`.

    Attributes:
        passed: True if every checked test point lies inside the tube (boundaries included).
        max_violation: Largest distance of a test point outside the tube, in the signal's unit
            (0.0 if all points are inside; ``inf`` for a non-finite test value).
        fraction: Worst fraction of the tube's half-height used: the largest distance of a test
            point beyond the band of reference values within +-X of its time, divided by Y.
            0 means on the (time-tolerant) reference curve, 1 means on the tube boundary, and
            values above 1 mean failure.  ``0.1`` is "10x inside the tube".
        t_worst: Time of the test point with the largest fraction (NaN if nothing was checked).
        n_checked: Number of test points checked.
        n_failed: Number of test points outside the tube.
        X: Half-width of the rectangles (time).
        Y: Half-height of the rectangles (value).
        y_worst: Test value at ``t_worst``.
        lower_worst: Lower tube envelope at ``t_worst``.
        upper_worst: Upper tube envelope at ``t_worst``.
    """

    passed: bool
    max_violation: float
    fraction: float
    t_worst: float
    n_checked: int
    n_failed: int
    X: float
    Y: float
    y_worst: float = float("nan")
    lower_worst: float = float("nan")
    upper_worst: float = float("nan")

    def summary(self) -> str:
        """One line: verdict, fraction, worst time and tube size."""
        verdict = "passed" if self.passed else f"FAILED ({self.n_failed}/{self.n_checked} points)"
        return (
            f"{verdict}, worst fraction {self.fraction:.3g} of Y at t={self.t_worst:.9g} "
            f"(y={self.y_worst:.9g}, tube [{self.lower_worst:.9g}, {self.upper_worst:.9g}]), "
            f"max violation {self.max_violation:.3g}, X={self.X:.3g}, Y={self.Y:.3g}"
        )


def tube_size(
    t_ref: ArrayLike,
    y_ref: ArrayLike,
    tol: float = DEFAULT_TOLERANCE,
    nominal: float = NOMINAL_V203,
) -> tuple[float, float]:
    """Half-width X and half-height Y of the csv-compare rectangles ("former base and ratio").

    Args:
        t_ref: Reference time values.
        y_ref: Reference signal values.
        tol: Relative tolerance (csv-compare ``--tolerance``).
        nominal: Lower bound of ``baseY`` (1e-12 in v2.0.3, 0.001 since v2.1.0).

    Returns:
        ``(X, Y)`` with ``X = tol * max(t_max - t_min, |t_min|)`` and
        ``Y = tol * max(y_max - y_min, |y_min|, nominal)``.
    """
    t = np.asarray(t_ref, dtype=float)
    y = np.asarray(y_ref, dtype=float)
    if t.size == 0 or y.size == 0:
        raise ValueError("empty reference")
    t_min, t_max = float(t.min()), float(t.max())
    y_min, y_max = float(y.min()), float(y.max())
    base_x = max(t_max - t_min, abs(t_min), 1e-12)
    base_y = max(y_max - y_min, abs(y_min), nominal)
    return tol * base_x, tol * base_y


def _sparse_table(values: NDArray[np.float64], op: np.ufunc) -> NDArray[np.float64]:
    """Row k holds ``op`` over ``values[i : i + 2**k]`` (padded with the identity past the end)."""
    n = values.size
    levels = max(1, int(np.floor(np.log2(n))) + 1)
    fill = -np.inf if op is np.maximum else np.inf
    table = np.full((levels, n), fill)
    table[0] = values
    for k in range(1, levels):
        half = 1 << (k - 1)
        table[k, : n - half] = op(table[k - 1, : n - half], table[k - 1, half:])
        table[k, n - half :] = table[k - 1, n - half :]
    return table


def _range_query(
    table: NDArray[np.float64], lo: NDArray[np.intp], hi: NDArray[np.intp], op: np.ufunc
) -> NDArray[np.float64]:
    """``op`` over ``values[lo:hi]`` for each pair; the identity for empty ranges."""
    fill = -np.inf if op is np.maximum else np.inf
    out = np.full(lo.shape, fill)
    length = hi - lo
    ok = length > 0
    if np.any(ok):
        k = np.floor(np.log2(length[ok])).astype(np.intp)
        a = table[k, lo[ok]]
        b = table[k, hi[ok] - (np.intp(1) << k)]
        out[ok] = op(a, b)
    return out


def _interp_ref(
    t: NDArray[np.float64], y: NDArray[np.float64], s: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Linear interpolation of the reference at times ``s`` within ``[t[0], t[-1]]``.

    Uses the segment that starts at the last row with ``t_i <= s``, so it never interpolates
    across a duplicated time (at a duplicated time it returns the right limit, or the left one
    at the very end).  Callers only use it at window ends, where every row at that exact time is
    also inside the window.
    """
    n = t.size
    if n == 1:
        return np.full(s.shape, y[0])
    idx = np.clip(np.searchsorted(t, s, side="right") - 1, 0, n - 2)
    t0, t1 = t[idx], t[idx + 1]
    y0, y1 = y[idx], y[idx + 1]
    dt = t1 - t0
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(dt > 0, (s - t0) / np.where(dt > 0, dt, 1.0), 0.0)
    return y0 + np.clip(w, 0.0, 1.0) * (y1 - y0)


def _window_band(
    t: NDArray[np.float64], y: NDArray[np.float64], s: NDArray[np.float64], X: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Min and max of the reference polyline over ``[s - X, s + X]``, and the in-range mask."""
    if t.ndim != 1 or t.shape != y.shape or t.size == 0:
        raise ValueError("t_ref and y_ref must be non-empty 1-D arrays of the same length")
    if np.any(np.diff(t) < 0):
        raise ValueError("t_ref must be non-decreasing")
    if not np.all(np.isfinite(y)):
        raise ValueError("reference values must be finite")
    inside = (s >= t[0] - X) & (s <= t[-1] + X)
    a = np.clip(s - X, t[0], t[-1])
    b = np.clip(s + X, t[0], t[-1])
    lo = np.searchsorted(t, a, side="left")
    hi = np.searchsorted(t, b, side="right")
    ya = _interp_ref(t, y, a)
    yb = _interp_ref(t, y, b)
    vmax = np.maximum(
        _range_query(_sparse_table(y, np.maximum), lo, hi, np.maximum), np.maximum(ya, yb)
    )
    vmin = np.minimum(
        _range_query(_sparse_table(y, np.minimum), lo, hi, np.minimum), np.minimum(ya, yb)
    )
    return vmin, vmax, inside


def tube_envelopes(
    t_ref: ArrayLike,
    y_ref: ArrayLike,
    t_eval: ArrayLike,
    X: float,
    Y: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Lower and upper tube envelopes at ``t_eval``.

    Args:
        t_ref: Reference times (non-decreasing; duplicated rows allowed).
        y_ref: Reference values.
        t_eval: Times at which to evaluate the envelopes.
        X: Rectangle half-width.
        Y: Rectangle half-height.

    Returns:
        ``(lower, upper, inside)``: the envelopes, and a mask of the ``t_eval`` that lie in the
        tube's time range ``[t_start - X, t_end + X]`` (elsewhere the envelopes are NaN).
    """
    t = np.asarray(t_ref, dtype=float)
    y = np.asarray(y_ref, dtype=float)
    s = np.asarray(t_eval, dtype=float)
    vmin, vmax, inside = _window_band(t, y, s, X)
    return np.where(inside, vmin - Y, np.nan), np.where(inside, vmax + Y, np.nan), inside


def tube_check(
    t_ref: ArrayLike,
    y_ref: ArrayLike,
    t_test: ArrayLike,
    y_test: ArrayLike,
    tol: float = DEFAULT_TOLERANCE,
    nominal: float = NOMINAL_V203,
) -> TubeReport:
    """Check a test signal against the csv-compare tube around a reference signal.

    Args:
        t_ref: Reference times, non-decreasing; keep the duplicated rows at events.
        y_ref: Reference values.
        t_test: Test times (duplicated rows allowed; every row is checked).
        y_test: Test values.
        tol: Relative tolerance (csv-compare ``--tolerance``, 2e-3 for the MSL).
        nominal: Lower bound of ``baseY`` (see :func:`tube_size`).

    Returns:
        A :class:`TubeReport`.  Non-finite test values count as failures.
    """
    tt = np.asarray(t_test, dtype=float)
    yt = np.asarray(y_test, dtype=float)
    if tt.ndim != 1 or tt.shape != yt.shape:
        raise ValueError("t_test and y_test must be 1-D arrays of the same length")
    t = np.asarray(t_ref, dtype=float)
    y = np.asarray(y_ref, dtype=float)
    X, Y = tube_size(t, y, tol, nominal)
    vmin, vmax, inside = _window_band(t, y, tt, X)
    tt, yt, vmin, vmax = tt[inside], yt[inside], vmin[inside], vmax[inside]
    lower, upper = vmin - Y, vmax + Y
    n = int(tt.size)
    if n == 0:
        return TubeReport(True, 0.0, 0.0, float("nan"), 0, 0, X, Y)
    finite = np.isfinite(yt)
    # distance beyond the band [vmin, vmax] of reference values within +-X of the test time
    excess = np.where(finite, np.maximum(np.maximum(yt - vmax, vmin - yt), 0.0), np.inf)
    outside = ~finite | (yt < lower) | (yt > upper)
    violation = np.where(outside, np.maximum(excess - Y, 0.0), 0.0)
    k = int(np.argmax(excess))
    return TubeReport(
        passed=not bool(np.any(outside)),
        max_violation=float(violation.max()),
        fraction=float(excess[k] / Y),
        t_worst=float(tt[k]),
        n_checked=n,
        n_failed=int(np.count_nonzero(outside)),
        X=X,
        Y=Y,
        y_worst=float(yt[k]),
        lower_worst=float(lower[k]),
        upper_worst=float(upper[k]),
    )


def _reference_csv(case_dir: Path) -> Path:
    name = case_dir.name.split("_", 1)[-1]
    candidate = case_dir / f"{name}.csv"
    if candidate.is_file():
        return candidate
    others = [
        p
        for p in sorted(case_dir.glob("*.csv"))
        if p.name not in ("events.csv", "summary_21pts.csv")
    ]
    if len(others) != 1:
        raise FileNotFoundError(f"no unique reference CSV in {case_dir}")
    return others[0]


def read_reference(case_dir: str | Path) -> dict[str, NDArray[np.float64]]:
    """Read the reference CSV of one case folder (e.g. ``msl_refdata/Rotational_First``).

    The file is ``<Name>.csv`` for a folder ``<Domain>_<Name>`` (otherwise the only CSV that is
    not ``events.csv`` or ``summary_21pts.csv``).  All rows are kept, including the duplicated
    time rows at events and at the end.

    Args:
        case_dir: The case folder.

    Returns:
        Column name (``"time"``, ``"J1.w"``, ...) to a float array, in file order.
    """
    path = _reference_csv(Path(case_dir))
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    header = [h.strip() for h in rows[0]]
    data = np.array([[float(v) for v in r] for r in rows[1:] if r], dtype=float)
    if data.ndim != 2 or data.shape[1] != len(header):
        raise ValueError(f"{path}: ragged CSV")
    return {name: data[:, i].copy() for i, name in enumerate(header)}


def read_comparison_signals(case_dir: str | Path) -> list[str]:
    """The variables listed in ``comparisonSignals.txt`` (without ``time``)."""
    text = (Path(case_dir) / "comparisonSignals.txt").read_text()
    return [s.strip() for s in text.splitlines() if s.strip() and s.strip() != "time"]


def read_events(case_dir: str | Path) -> list[dict[str, object]]:
    """Rows of ``events.csv`` as dicts: ``time``, ``kind``, ``variable``, ``old``, ``new``.

    ``old``/``new`` are floats, or None where empty.  ``kind`` is ``duplicated_time_row``,
    ``initial`` or ``change``.
    """
    out: list[dict[str, object]] = []
    with (Path(case_dir) / "events.csv").open(newline="") as f:
        for row in csv.DictReader(f):
            out.append(
                {
                    "time": float(row["time"]),
                    "kind": row["kind"],
                    "variable": row["variable"],
                    "old": float(row["old"]) if row["old"] else None,
                    "new": float(row["new"]) if row["new"] else None,
                }
            )
    return out
