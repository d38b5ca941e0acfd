"""Two-stage calibration of the dynamic (Hrovat-Tobler) torque converter
(docs/torque-converter.md, "Calibration").

Stage 1 (`fit_steady`): fit the geometry and losses so that the model's steady state reproduces
given curves K(SR), TR(SR). The steady states come from the Rust element's own solver
(`drivefeel._core.converter_steady`); no equation of the model is written here.

Stage 2 (`fit_transient`): fit the inertial terms to a transient (time, impeller and turbine
speeds, impeller torque, optionally the load torque on the turbine) by simulating the dynamic
model, driven by the measured torques, and least squares on the measured speeds.

Needs SciPy (`scipy.optimize.least_squares`), imported when a fit runs.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from drivefeel import _core

Array = npt.NDArray[np.float64]

RPM = math.pi / 30.0
LBF_FT = 0.3048 * 4.4482216152605
#: K units accepted for the curves: factor from the unit to (rad/s)/sqrt(N m).
K_UNITS: dict[str, float] = {
    "rpm/sqrt(Nm)": RPM,
    "rpm/sqrt(lbf ft)": RPM / math.sqrt(LBF_FT),
    "rad/s/sqrt(Nm)": 1.0,
}

#: The illustrative ~250 mm parameter set shipped before calibration (docs/torque-converter.md);
#: stage 1 starts from it and keeps the keys it does not fit.
BASE: dict[str, float] = {
    "R_impeller": 0.115,
    "R_turbine": 0.070,
    "R_stator": 0.065,
    "alpha_impeller": 0.0,
    "alpha_turbine": -50.0,
    "alpha_stator": 48.0,
    "alpha_in_impeller": 0.0,
    "alpha_in_turbine": 0.0,
    "alpha_in_stator": -40.0,
    "S_impeller": 0.0,
    "S_turbine": -0.0054,
    "S_stator": 0.00035,
    "A_flow": 0.0084,
    "L_flow": 0.30,
    "C_shock_impeller": 1.0,
    "C_shock_turbine": 1.0,
    "C_shock_stator": 1.0,
    "C_friction": 0.5,
    "rho": 850.0,
    "J_impeller": 0.109,
    "J_turbine": 0.056,
    "J_stator": 0.01,
}

#: Stage-1 keys fitted by default, with their bounds. Fixed, because the steady curves cannot
#: determine them: R_impeller (the size: the capacity scales as D^5, and the curves fix only the
#: capacity); A_flow (exactly degenerate: A -> l A, every tan(alpha) -> l tan(alpha),
#: C_friction -> l^2 C_friction leaves every steady state unchanged); rho (scales every torque);
#: alpha_impeller and the impeller and turbine inlet angles (0: radial blades, design
#: incidence); C_friction, C_shock_impeller and C_shock_stator (the losses trade with each
#: other: fitting C_friction beside C_shock_turbine gives a singular value 1e-3 of the largest,
#: with the stator inlet angle free a stator coefficient is nearly degenerate too). R_stator's
#: lower bound, 0.43 R_impeller, is physical: past the coupling point the free stator turns at
#: about (R_turbine / R_stator)^2 w_turbine, and with a smaller stator radius it overspeeds so
#: far that the shock at the impeller inlet stalls the torus flow below SR 0.99 (the 4L60E fit
#: with a bound of 0.04 m ends on it and stalls at SR 0.984). The 4L60E fit ends on this bound.
STEADY_FIT: dict[str, tuple[float, float]] = {
    "R_turbine": (0.04, 0.112),
    "R_stator": (0.05, 0.112),
    "alpha_turbine": (-75.0, 30.0),
    "alpha_stator": (-30.0, 75.0),
    "alpha_in_stator": (-75.0, 75.0),
    "C_shock_turbine": (0.05, 5.0),
}

#: The keys a `geometry` table replaces (docs/torque-converter.md, "Parameters from geometry"):
#: a base with a torus keeps its radii, coupling terms, area and length from it, so stage 1 fits
#: only the angles and the loss of `STEADY_FIT` and stage 2 only the inertias.
GEOMETRY_REPLACES: tuple[str, ...] = (
    "R_impeller",
    "R_turbine",
    "R_stator",
    "S_impeller",
    "S_turbine",
    "S_stator",
    "A_flow",
    "L_flow",
)


def with_geometry(params: Mapping[str, Any], geometry: Mapping[str, float]) -> dict[str, Any]:
    """`params` with the torus `geometry` in place of the keys it replaces."""
    out = {k: v for k, v in params.items() if k not in GEOMETRY_REPLACES}
    out["geometry"] = {k: float(v) for k, v in geometry.items()}
    return out


def default_keys(
    default: Mapping[str, tuple[float, float]], params: Mapping[str, Any]
) -> dict[str, tuple[float, float]]:
    """The default fitted keys that `params` holds (a torus fixes the ones it replaces)."""
    return {k: b for k, b in default.items() if k in params}


#: Stage-2 keys fitted by default, with their bounds.
TRANSIENT_FIT: dict[str, tuple[float, float]] = {
    "J_impeller": (1e-3, 10.0),
    "J_turbine": (1e-3, 10.0),
    "L_flow": (0.01, 5.0),
}

#: Speed of the impeller in the steady-state evaluations (rad/s). The steady torques are
#: homogeneous of degree 2 in the speeds, so K and TR do not depend on it.
W_REF = 200.0


# curves ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Curves:
    """Steady converter curves: speed ratio, torque ratio, K-factor in rpm/sqrt(N m)."""

    sr: Array
    tr: Array
    k: Array

    def coupling_point(self) -> float:
        """The first speed ratio where TR reaches 1 (linear interpolation between the points;
        the stator starts to freewheel there). NaN when TR stays above 1."""
        d = self.tr - 1.0
        for i in range(len(d)):
            if d[i] <= 1e-9:
                if i == 0:
                    return float(self.sr[0])
                return float(
                    self.sr[i - 1] + d[i - 1] / (d[i - 1] - d[i]) * (self.sr[i] - self.sr[i - 1])
                )
        return math.nan

    @property
    def stall_tr(self) -> float:
        """TR at the first point (SR 0 for a complete table)."""
        return float(self.tr[0])


def read_curves(path: str | Path, k_unit: str = "rpm/sqrt(Nm)") -> Curves:
    """Read a CSV with a header naming the columns `SR`, `TR`, `K` (any order, other columns
    ignored; lines starting with # are comments). `k_unit` is the unit of K (see `K_UNITS`);
    the result holds K in rpm/sqrt(N m). Raises ValueError naming the file and line."""
    if k_unit not in K_UNITS:
        raise ValueError(f"unknown K unit {k_unit!r} (known: {', '.join(K_UNITS)})")
    p = Path(path)
    with p.open(newline="", encoding="utf-8") as f:
        rows = [(n, r) for n, r in enumerate(csv.reader(f), 1) if r and not r[0].startswith("#")]
    if not rows:
        raise ValueError(f"{p}: empty file")
    head = [h.strip() for h in rows[0][1]]
    missing = [c for c in ("SR", "TR", "K") if c not in head]
    if missing:
        raise ValueError(f"{p}:{rows[0][0]}: the header must name SR, TR and K; missing {missing}")
    cols: dict[str, list[float]] = {c: [] for c in ("SR", "TR", "K")}
    for n, r in rows[1:]:
        for c in cols:
            try:
                cols[c].append(float(r[head.index(c)]))
            except (ValueError, IndexError):
                raise ValueError(f"{p}:{n}: column {c}: not a number") from None
    sr, tr, k = (np.array(cols[c], dtype=float) for c in ("SR", "TR", "K"))
    if len(sr) < 3:
        raise ValueError(f"{p}: at least 3 points are needed, found {len(sr)}")
    if np.any(np.diff(sr) <= 0) or sr[0] < 0 or sr[-1] >= 1:
        raise ValueError(f"{p}: SR must increase strictly inside [0, 1)")
    if np.any(tr <= 0) or np.any(k <= 0) or not np.all(np.isfinite(np.r_[tr, k])):
        raise ValueError(f"{p}: TR and K must be positive numbers")
    return Curves(sr, tr, k * (K_UNITS[k_unit] / RPM))


# steady states through the Rust element ----------------------------------------------------


def params_toml(params: Mapping[str, Any]) -> str:
    """The parameters as the converter's TOML keys (full precision; a table such as
    `geometry` inline)."""
    return "".join(f"{k} = {_value(v, repr)}\n" for k, v in params.items())


def _value(v: Any, num: Callable[[float], str]) -> str:
    """A number, or a table of numbers inline, each written by `num`."""
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{k} = {num(float(x))}" for k, x in v.items()) + " }"
    return num(float(v))


def steady(
    params: Mapping[str, float],
    w_p: npt.ArrayLike,
    w_t: npt.ArrayLike,
    stator: str = "auto",
) -> dict[str, Array]:
    """Steady states of the dynamic model at the speeds `w_p`, `w_t` (rad/s) with the stator
    "auto" (one-way clutch), "held" or "free"; see `drivefeel._core.converter_steady`.
    Raises drivefeel.ModelError for bad parameters or a point without a steady flow."""
    wp = np.ascontiguousarray(np.atleast_1d(w_p), dtype=float)
    wt = np.ascontiguousarray(np.broadcast_to(np.atleast_1d(w_t), wp.shape), dtype=float)
    return dict(_core.converter_steady(params_toml(params), wp, wt, stator))


def steady_curves(params: Mapping[str, float], sr: npt.ArrayLike) -> tuple[Array, Array, Array]:
    """K (rpm/sqrt(N m)), TR and stator-free flags of the model at the speed ratios `sr`."""
    s = np.asarray(sr, dtype=float)
    r = steady(params, np.full(s.shape, W_REF), s * W_REF)
    tp = r["tau_impeller"]
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(tp > 0, W_REF / np.sqrt(np.maximum(tp, 0.0)) / RPM, np.inf)
        tr = np.where(tp > 0, r["tau_turbine"] / tp, np.nan)
    return k, tr, r["stator_free"]


def coupling_point(params: Mapping[str, float]) -> float:
    """The speed ratio where the held stator's torque changes sign (TR = 1): the stator starts
    to freewheel there. NaN when it does not happen below SR 0.999."""
    grid = np.linspace(0.0, 0.999, 200)
    ts = steady(params, np.full(grid.shape, W_REF), grid * W_REF, "held")["tau_stator"]
    idx = np.nonzero(ts < 0.0)[0]
    if len(idx) == 0:
        return math.nan
    i = int(idx[0])
    if i == 0:
        return 0.0
    lo, hi = float(grid[i - 1]), float(grid[i])
    f_lo, f_hi = float(ts[i - 1]), float(ts[i])
    for _ in range(40):  # regula falsi (Illinois) on the held stator torque
        m = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        fm = float(steady(params, [W_REF], [m * W_REF], "held")["tau_stator"][0])
        if fm >= 0.0:
            lo, f_lo = m, fm
            f_hi *= 0.5
        else:
            hi, f_hi = m, fm
            f_lo *= 0.5
        if hi - lo < 1e-10:
            break
    return 0.5 * (lo + hi)


# stage 1 -----------------------------------------------------------------------------------


@dataclass
class SteadyFit:
    """Result of stage 1."""

    params: dict[str, float]
    fitted: tuple[str, ...]
    sr_max: float
    rms_k: float  # relative RMS error of K over SR <= sr_max
    rms_tr: float  # relative RMS error of TR over SR <= sr_max
    stall_tr: float
    stall_tr_data: float
    coupling: float
    coupling_data: float
    stall_k: float
    nfev: int
    notes: list[str] = field(default_factory=list)

    def summary(self) -> str:
        return (
            f"K RMS {100 * self.rms_k:.2f} %, TR RMS {100 * self.rms_tr:.2f} % over SR 0 to "
            f"{self.sr_max:g}; stall TR {self.stall_tr:.4f} (data {self.stall_tr_data:.4f}), "
            f"stall K {self.stall_k:.1f} rpm/sqrt(N m); coupling point SR {self.coupling:.4f} "
            f"(data {self.coupling_data:.4f})"
        )


def _errors(
    params: Mapping[str, float], curves: Curves, sr_max: float
) -> tuple[Array, Array, float, float]:
    sel = curves.sr <= sr_max + 1e-12
    k, tr, _ = steady_curves(params, curves.sr[sel])
    ek = k / curves.k[sel] - 1.0
    et = tr / curves.tr[sel] - 1.0
    return ek, et, float(tr[0]) if curves.sr[0] == 0 else float("nan"), coupling_point(params)


def fit_steady(
    curves: Curves,
    *,
    base: Mapping[str, float] | None = None,
    keys: Mapping[str, tuple[float, float]] | None = None,
    sr_max: float = 0.9,
    weight_stall: float = 1.0,
    weight_coupling: float = 1.0,
) -> SteadyFit:
    """Stage 1: least squares on the relative errors of K and TR at the curve points with
    SR <= sr_max, plus `weight_stall` x the stall TR error and `weight_coupling` x the coupling
    point error (both absolute). `keys` maps the fitted keys to bounds (default `STEADY_FIT`);
    the others keep the values of `base` (default `BASE`)."""
    from scipy.optimize import least_squares

    p0 = dict(BASE if base is None else base)
    bounds = dict(default_keys(STEADY_FIT, p0) if keys is None else keys)
    names = tuple(bounds)
    lo = np.array([bounds[n][0] for n in names])
    hi = np.array([bounds[n][1] for n in names])
    x0 = np.clip(np.array([p0[n] for n in names], dtype=float), lo, hi)
    scale = np.maximum(np.abs(x0), 1e-3 * (hi - lo))
    # the stall penalty needs a point at SR 0
    stall_data = curves.stall_tr if curves.sr[0] == 0 else math.nan
    cp_data = curves.coupling_point()

    def params_of(z: Array) -> dict[str, float]:
        p = dict(p0)
        p.update({n: float(v) for n, v in zip(names, z * scale, strict=True)})
        return p

    def residuals(z: Array) -> Array:
        p = params_of(z)
        try:
            ek, et, st, cp = _errors(p, curves, sr_max)
        except _core.ModelError:
            # a parameter set without a steady flow somewhere: a large constant penalty
            n = 2 * int(np.sum(curves.sr <= sr_max + 1e-12)) + 2
            return np.full(n, 10.0)
        pen = [
            weight_stall * (st - stall_data) if math.isfinite(stall_data) else 0.0,
            weight_coupling * ((cp if math.isfinite(cp) else 1.0) - cp_data)
            if math.isfinite(cp_data)
            else 0.0,
        ]
        r = np.concatenate([ek, et, pen])
        # a parameter set without flow somewhere (zero torque, K infinite): a large penalty
        return np.where(np.isfinite(r), r, 10.0)

    sol = least_squares(
        residuals, x0 / scale, bounds=(lo / scale, hi / scale), x_scale=1.0, diff_step=1e-6
    )
    # the values as written to a file (6 significant digits), so that the numbers reported
    # are those of the written block
    p = rounded(params_of(sol.x))
    ek, et, st, cp = _errors(p, curves, sr_max)
    k0, _, _ = steady_curves(p, [0.0])
    notes = [f"fixed: {', '.join(k for k in p if k not in names)}"]

    def at_lower(n: str) -> bool:
        return p[n] <= bounds[n][0] + 1e-6 * abs(bounds[n][0]) + 1e-12

    def at_upper(n: str) -> bool:
        return p[n] >= bounds[n][1] - 1e-6 * abs(bounds[n][1]) - 1e-12

    on_bound = [
        f"{n} = {p[n]:g} ({'lower' if at_lower(n) else 'upper'})"
        for n in names
        if at_lower(n) or at_upper(n)
    ]
    if on_bound:
        notes.append(f"on a bound: {', '.join(on_bound)}")
    return SteadyFit(
        params=p,
        fitted=names,
        sr_max=sr_max,
        rms_k=float(np.sqrt(np.mean(ek**2))),
        rms_tr=float(np.sqrt(np.mean(et**2))),
        stall_tr=st,
        stall_tr_data=stall_data,
        coupling=cp,
        coupling_data=cp_data,
        stall_k=float(k0[0]),
        nfev=int(sol.nfev),
        notes=notes,
    )


DYNAMIC_KEY_ORDER: tuple[str, ...] = tuple(BASE)


def converter_block(
    params: Mapping[str, float], comments: Sequence[str] = (), name: str = "tc"
) -> str:
    """A `[[element]]`-ready TOML block of the dynamic converter with `params`, preceded by
    `comments` (one `#` line each)."""
    lines = [f"# {c}" for c in comments]
    lines += ["[[element]]", 'type = "TorqueConverter"', f'name = "{name}"', 'model = "dynamic"']
    order = [k for k in DYNAMIC_KEY_ORDER if k in params] + [
        k for k in params if k not in DYNAMIC_KEY_ORDER
    ]
    lines += [f"{k} = {_value(params[k], _num)}" for k in order]
    return "\n".join(lines) + "\n"


def _num(x: float) -> str:
    return repr(float(f"{x:.6g}"))


def rounded(params: Mapping[str, Any]) -> dict[str, Any]:
    """The parameters as written to a file (6 significant digits)."""
    return {
        k: {g: float(_num(x)) for g, x in v.items()} if isinstance(v, Mapping) else float(_num(v))
        for k, v in params.items()
    }


def plot_steady_fit(fit: SteadyFit, curves: Curves, path: str | Path, fmt: str = "png") -> None:
    """Fitted against given curves: K and TR over SR, the coupling points marked."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    sr = np.linspace(0.0, min(0.98, float(curves.sr[-1]) + 0.02), 120)
    k, tr, _ = steady_curves(fit.params, sr)
    fig = Figure(figsize=(7.5, 6.5))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(sr, k, label="dynamic model, steady state")
    ax1.plot(curves.sr, curves.k, "o", label="given")
    ax1.set_ylabel("K [rpm/sqrt(N·m)]")
    ax1.set_title(
        f"K RMS {100 * fit.rms_k:.2f} %, TR RMS {100 * fit.rms_tr:.2f} % (SR <= {fit.sr_max:g})"
    )
    ax1.legend()
    ax2.plot(sr, tr, label="dynamic model, steady state")
    ax2.plot(curves.sr, curves.tr, "o", label="given")
    for x, ls, lab in ((fit.coupling, "-", "model"), (fit.coupling_data, "--", "data")):
        if math.isfinite(x):
            ax2.axvline(x, color="grey", ls=ls, lw=0.8, label=f"coupling point ({lab}) {x:.3f}")
    ax2.set_ylabel("TR [-]")
    ax2.set_xlabel("SR [-]")
    ax2.legend()
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(str(path), format=fmt)


def steady_comments(fit: SteadyFit) -> list[str]:
    return [
        "dynamic torque converter calibrated by `drivefeel calibrate-tc` (stage 1, steady state)",
        fit.summary(),
        f"fitted: {', '.join(fit.fitted)}",
        *fit.notes,
    ]


# stage 2 -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Transient:
    """A measured transient: time (s), impeller and turbine speeds (rad/s), the torque applied
    to the impeller shaft (N m, e.g. the engine torque minus the engine's own inertia torque,
    or a dynamometer's) and the torque the load applies to the turbine shaft (N m, negative
    when it brakes; zero when the turbine only drives its own inertia)."""

    t: Array
    w_impeller: Array
    w_turbine: Array
    tau_impeller: Array
    tau_load: Array


TRANSIENT_COLUMNS = ("time", "w_impeller", "w_turbine", "tau_impeller")


def read_transient(path: str | Path) -> Transient:
    """Read a CSV with a header naming `time`, `w_impeller`, `w_turbine`, `tau_impeller` and
    optionally `tau_load` (SI units; # lines are comments). Raises ValueError naming the file
    and line."""
    p = Path(path)
    with p.open(newline="", encoding="utf-8") as f:
        rows = [(n, r) for n, r in enumerate(csv.reader(f), 1) if r and not r[0].startswith("#")]
    if not rows:
        raise ValueError(f"{p}: empty file")
    head = [h.strip() for h in rows[0][1]]
    missing = [c for c in TRANSIENT_COLUMNS if c not in head]
    if missing:
        raise ValueError(
            f"{p}:{rows[0][0]}: the header must name {', '.join(TRANSIENT_COLUMNS)} "
            f"(and optionally tau_load); missing {missing}"
        )
    names = [*TRANSIENT_COLUMNS, *(["tau_load"] if "tau_load" in head else [])]
    cols: dict[str, list[float]] = {c: [] for c in names}
    for n, r in rows[1:]:
        for c in names:
            try:
                cols[c].append(float(r[head.index(c)]))
            except (ValueError, IndexError):
                raise ValueError(f"{p}:{n}: column {c}: not a number") from None
    a = {c: np.array(v, dtype=float) for c, v in cols.items()}
    if len(a["time"]) < 10 or np.any(np.diff(a["time"]) <= 0):
        raise ValueError(f"{p}: time must increase strictly over at least 10 rows")
    if not all(np.all(np.isfinite(v)) for v in a.values()):
        raise ValueError(f"{p}: every value must be a finite number")
    load = a.get("tau_load", np.zeros_like(a["time"]))
    return Transient(a["time"], a["w_impeller"], a["w_turbine"], a["tau_impeller"], load)


def _table(t: Array, y: Array) -> str:
    return "[" + ", ".join(f"[{float(a)!r}, {float(b)!r}]" for a, b in zip(t, y, strict=True)) + "]"


def transient_model(
    params: Mapping[str, float],
    t: Array,
    tau_impeller: Array,
    tau_load: Array,
    w_impeller0: float,
    w_turbine0: float,
    *,
    side_inertia: tuple[float, float] = (1e-6, 1e-6),
    rtol: float = 1e-8,
) -> str:
    """The model file of a transient test: the measured impeller torque (a time table) on the
    impeller, the measured load torque on the turbine, the stator on a freewheel to a fixed
    case, started at the measured speeds with the steady torus flow there (the stage-1 steady
    solver). `side_inertia` are known inertias rigidly on the impeller and turbine shafts
    (kg m^2, > 0, not fitted: an engine, a dynamometer); they carry the initial speeds."""
    q0 = float(steady(params, [w_impeller0], [w_turbine0])["Q"][0])
    dt = float(np.min(np.diff(t)))
    return f"""
[model]
name = "ConverterTransient"
[simulation]
start_time = {float(t[0])!r}
stop_time = {float(t[-1])!r}
output_interval = {dt!r}
rtol = {rtol!r}
atol = {rtol!r}
outputs = ["tc.w_impeller", "tc.w_turbine"]
[network]
connections = [
  ["drive.flange", "imp_side.flange_a"], ["imp_side.flange_b", "tc.impeller"],
  ["tc.turbine", "tur_side.flange_a"], ["tur_side.flange_b", "load.flange"],
  ["case.flange", "owc.flange_a"], ["owc.flange_b", "tc.stator"],
]
[[element]]
type = "Torque"
name = "drive"
tau = "tau_impeller"
[[element]]
type = "Inertia"
name = "imp_side"
J = {side_inertia[0]!r}
w_start = {float(w_impeller0)!r}
[[element]]
type = "Inertia"
name = "tur_side"
J = {side_inertia[1]!r}
w_start = {float(w_turbine0)!r}
[[element]]
type = "Torque"
name = "load"
tau = "tau_load"
[[element]]
type = "Fixed"
name = "case"
[[element]]
type = "OneWayClutch"
name = "owc"
fn_max = 1.0
f_normalized = 0.0
{converter_block({**params, "Q_start": q0})}
[[signal]]
type = "Table"
name = "tau_impeller"
table = {_table(t, tau_impeller)}
[[signal]]
type = "Table"
name = "tau_load"
table = {_table(t, tau_load)}
"""


def simulate_transient(
    params: Mapping[str, float],
    data: Transient,
    *,
    side_inertia: tuple[float, float] = (1e-6, 1e-6),
    rtol: float = 1e-8,
    w0: tuple[float, float] | None = None,
) -> tuple[Array, Array]:
    """Impeller and turbine speeds of the model driven by the measured torques, at the
    measured times, started at `w0` (default: the first measured speeds)."""
    import drivefeel

    if w0 is None:
        w0 = (float(data.w_impeller[0]), float(data.w_turbine[0]))
    text = transient_model(
        params,
        data.t,
        data.tau_impeller,
        data.tau_load,
        w0[0],
        w0[1],
        side_inertia=side_inertia,
        rtol=rtol,
    )
    r = drivefeel.loads(text, "<transient>").simulate()
    t = r["time"]
    return np.interp(data.t, t, r["tc.w_impeller"]), np.interp(data.t, t, r["tc.w_turbine"])


def synthetic_transient(
    params: Mapping[str, float],
    t: Array,
    tau_impeller: Array,
    tau_load: Array,
    w_impeller0: float,
    w_turbine0: float,
    *,
    noise: float = 0.0,
    seed: int = 0,
    side_inertia: tuple[float, float] = (1e-6, 1e-6),
) -> Transient:
    """A transient produced by the dynamic model with `params`, driven by the given torques,
    with Gaussian noise of standard deviation `noise` (rad/s) on both speeds (NumPy generator
    seeded with `seed`): test data for stage 2."""
    clean = Transient(
        t, np.full_like(t, w_impeller0), np.full_like(t, w_turbine0), tau_impeller, tau_load
    )
    wp, wt = simulate_transient(params, clean, side_inertia=side_inertia, rtol=1e-10)
    rng = np.random.default_rng(seed)
    return Transient(
        t,
        wp + noise * rng.standard_normal(len(t)),
        wt + noise * rng.standard_normal(len(t)),
        tau_impeller,
        tau_load,
    )


def write_transient(data: Transient, path: str | Path) -> None:
    """Write a transient in the CSV format `read_transient` reads."""
    with Path(path).open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow([*TRANSIENT_COLUMNS, "tau_load"])
        for row in zip(
            data.t, data.w_impeller, data.w_turbine, data.tau_impeller, data.tau_load, strict=True
        ):
            w.writerow([repr(float(x)) for x in row])


@dataclass
class TransientFit:
    """Result of stage 2."""

    params: dict[str, float]
    fitted: tuple[str, ...]
    initial: dict[str, float]
    rms_w_impeller: float  # rad/s
    rms_w_turbine: float  # rad/s
    nfev: int
    w_impeller: Array
    w_turbine: Array

    def summary(self) -> str:
        vals = ", ".join(f"{k} = {self.params[k]:.5g}" for k in self.fitted)
        return (
            f"{vals}; RMS speed error impeller {self.rms_w_impeller:.3g} rad/s, "
            f"turbine {self.rms_w_turbine:.3g} rad/s ({self.nfev} residual evaluations)"
        )


def fit_transient(
    data: Transient,
    params: Mapping[str, float],
    *,
    keys: Mapping[str, tuple[float, float]] | None = None,
    side_inertia: tuple[float, float] = (1e-6, 1e-6),
    rtol: float = 1e-8,
) -> TransientFit:
    """Stage 2: fit the inertial keys (default `TRANSIENT_FIT`: J_impeller, J_turbine,
    L_flow) by least squares on the measured impeller and turbine speeds, the model driven by
    the measured torques; the other keys keep `params` (the stage-1 result). The residuals are
    the speed errors divided by each signal's range. Starts from `params`' values. The two
    initial speeds are fitted too (nuisance parameters, started at the first samples), so that
    the noise of the first sample does not bias the fit."""
    from scipy.optimize import least_squares

    p0 = dict(params)
    bounds = dict(default_keys(TRANSIENT_FIT, params) if keys is None else keys)
    names = tuple(bounds)
    lo = np.array([bounds[n][0] for n in names])
    hi = np.array([bounds[n][1] for n in names])
    x0 = np.clip(np.array([p0[n] for n in names], dtype=float), lo, hi)
    span = [max(float(np.ptp(w)), 1e-9) for w in (data.w_impeller, data.w_turbine)]
    w_first = np.array([data.w_impeller[0], data.w_turbine[0]], dtype=float)
    # the initial speeds are scaled by the speed spans (they move by a fraction of the noise)
    scale = np.r_[np.abs(x0), span]
    lo = np.r_[lo, -np.inf, -np.inf]
    hi = np.r_[hi, np.inf, np.inf]
    z_first = np.r_[x0, w_first] / scale

    def params_of(z: Array) -> dict[str, float]:
        p = dict(p0)
        p.update(
            {n: float(v) for n, v in zip(names, z[: len(names)] * scale[: len(names)], strict=True)}
        )
        return p

    def w0_of(z: Array) -> tuple[float, float]:
        w = z[len(names) :] * scale[len(names) :]
        return float(w[0]), float(w[1])

    def residuals(z: Array) -> Array:
        wp, wt = simulate_transient(
            params_of(z), data, side_inertia=side_inertia, rtol=rtol, w0=w0_of(z)
        )
        return np.concatenate([(wp - data.w_impeller) / span[0], (wt - data.w_turbine) / span[1]])

    sol = least_squares(residuals, z_first, bounds=(lo / scale, hi / scale), diff_step=1e-4)
    p = rounded(params_of(sol.x))
    wp, wt = simulate_transient(p, data, side_inertia=side_inertia, rtol=rtol, w0=w0_of(sol.x))
    return TransientFit(
        params=p,
        fitted=names,
        initial={n: p0[n] for n in names},
        rms_w_impeller=float(np.sqrt(np.mean((wp - data.w_impeller) ** 2))),
        rms_w_turbine=float(np.sqrt(np.mean((wt - data.w_turbine) ** 2))),
        nfev=int(sol.nfev),
        w_impeller=wp,
        w_turbine=wt,
    )


def plot_transient_fit(
    fit: TransientFit, data: Transient, path: str | Path, fmt: str = "png"
) -> None:
    """Measured against fitted speeds, and the driving torques."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 6.5))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(data.t, data.w_impeller, ".", ms=2, label="impeller, measured")
    ax1.plot(data.t, fit.w_impeller, label="impeller, fitted model")
    ax1.plot(data.t, data.w_turbine, ".", ms=2, label="turbine, measured")
    ax1.plot(data.t, fit.w_turbine, label="turbine, fitted model")
    ax1.set_ylabel("speed [rad/s]")
    ax1.set_title(fit.summary().replace("; ", "\n"), fontsize=8)
    ax1.legend(fontsize=8)
    ax2.plot(data.t, data.tau_impeller, label="impeller torque")
    ax2.plot(data.t, data.tau_load, label="load torque on the turbine")
    ax2.set_ylabel("torque [N·m]")
    ax2.set_xlabel("time [s]")
    ax2.legend(fontsize=8)
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(str(path), format=fmt)
