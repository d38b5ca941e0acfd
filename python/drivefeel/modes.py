"""Modal analysis: eigenfrequencies, damping ratios and mode shapes of a model linearized about
an operating point (docs/modes.md).

The core linearizes the network within its friction modes at the operating point (stuck
elements locked, sliding and free ones open): ``z' = A z`` with ``z`` the independent velocities
(a stuck clutch merges its two DOFs into one) and the element states (spring twists, ...). Here
``A v = lam v`` is solved (``numpy.linalg.eig``, LAPACK ``dgeev``) and each eigenvalue classified:

- a complex pair ``lam = sigma +- i w_d``: an **oscillatory** mode with undamped natural
  frequency ``f_n = |lam| / (2 pi)``, damping ratio ``zeta = -sigma / |lam|``, damped
  frequency ``f_d = w_d / (2 pi) = f_n sqrt(1 - zeta^2)`` (what a simulation shows) and decay
  time constant ``-1 / sigma``;
- a real ``lam`` (a member of an overdamped pair, or a first-order state): a **non-oscillatory**
  mode with time constant ``tau = -1 / lam`` (negative: it grows);
- ``|lam| <= zero_tol * max|lam|``: a **rigid-body** mode (the whole driveline turning freely,
  or a constant twist), reported separately.

Mode shape: the velocity part of the eigenvector mapped to every DOF of the network
(``u = dof_map v_q``), scaled so that the largest ``|u_j|`` is 1 with phase 0; a DOF "moves" when
``|u_j| > move_threshold`` (default 0.05).
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

OSCILLATORY = "oscillatory"
REAL = "real"
RIGID = "rigid"

_MODE_NAMES = {-1.0: "sliding backward", 0.0: "stuck", 1.0: "sliding forward", 2.0: "free"}


@dataclass(frozen=True)
class Linearization:
    """The linear model ``z' = A z`` about an operating point (``Model.linearize``)."""

    time: float
    """Time of the operating point (s)."""
    a: NDArray[np.float64]
    """State matrix ``A = dz'/dz`` (n x n)."""
    state_names: list[str]
    """Velocity states by the bodies of their DOF (merged DOFs joined by `` & ``), element
    states ``<element>.x``."""
    is_velocity: list[bool]
    dof_map: NDArray[np.float64]
    """``u = dof_map @ z[is_velocity]``: every DOF's velocity from the velocity states."""
    dof_names: list[str]
    """Each DOF's node (its flanges)."""
    dof_labels: list[str]
    """Each DOF by the bodies on it (``J1``, ``J2+J3``), else its node name."""
    state: NDArray[np.float64]
    """``z`` at the operating point."""
    friction_modes: dict[str, float]
    """Mode code per friction element: -1 / 1 sliding, 0 stuck, 2 free."""
    fd_error: float
    """Estimated relative finite-difference error of ``a``."""

    @classmethod
    def from_raw(cls, raw: dict[str, Any]) -> Linearization:
        n = int(raw["n"])
        nq = sum(raw["is_velocity"])
        return cls(
            time=float(raw["time"]),
            a=np.asarray(raw["a"], dtype=np.float64).reshape(n, n),
            state_names=list(raw["state_names"]),
            is_velocity=list(raw["is_velocity"]),
            dof_map=np.asarray(raw["dof_map"], dtype=np.float64).reshape(int(raw["n_dof"]), nq),
            dof_names=list(raw["dof_names"]),
            dof_labels=list(raw["dof_labels"]),
            state=np.asarray(raw["state"], dtype=np.float64),
            friction_modes=dict(raw["friction_modes"]),
            fd_error=float(raw["fd_error"]),
        )


class Linearizable(Protocol):
    """What `modes` asks of a model: its linearization (`drivefeel.Model` has one). A protocol,
    so that this module needs nothing of `drivefeel.model`, which builds on it."""

    def linearize(self, t: float | None = None) -> Linearization: ...


@dataclass(frozen=True)
class Mode:
    """One mode. Frequencies in Hz, times in s; None where a quantity does not apply."""

    kind: str
    """``"oscillatory"``, ``"real"`` (non-oscillatory) or ``"rigid"``."""
    eigenvalue: complex
    """``lam`` (1/s); for an oscillatory mode the one with ``Im lam > 0``."""
    frequency: float | None
    """Undamped natural frequency ``|lam| / (2 pi)`` (oscillatory modes)."""
    damped_frequency: float | None
    """``Im lam / (2 pi)``: the frequency a free vibration oscillates at."""
    damping_ratio: float | None
    """``-Re lam / |lam|`` (oscillatory modes)."""
    time_constant: float | None
    """``-1 / Re lam`` (inf for an undamped oscillation; negative: the mode grows)."""
    shape: dict[str, complex]
    """Velocity amplitude per DOF label, largest magnitude 1 with phase 0."""
    moving: tuple[str, ...]
    """The DOFs with ``|shape| > move_threshold``, largest first."""
    state_shape: dict[str, complex]
    """The whole eigenvector per state name, scaled the same way."""

    def describe_shape(self) -> str:
        """``J1 1.00, J2 0.18 @ 180 deg`` for the moving DOFs."""
        parts = []
        for name in self.moving:
            c = self.shape[name]
            deg = math.degrees(cmath.phase(c))
            ph = "" if abs(deg) < 0.5 else f" @ {deg:+.0f} deg"
            parts.append(f"{name} {abs(c):.2f}{ph}")
        return ", ".join(parts) if parts else "(no DOF moves: element states only)"

    def to_dict(self) -> dict[str, Any]:
        def cplx(c: complex) -> dict[str, float]:
            return {"magnitude": abs(c), "phase_deg": math.degrees(cmath.phase(c))}

        def num(x: float | None) -> float | None:
            return x if x is not None and math.isfinite(x) else None

        return {
            "kind": self.kind,
            "eigenvalue": {"re": self.eigenvalue.real, "im": self.eigenvalue.imag},
            "frequency_hz": num(self.frequency),
            "damped_frequency_hz": num(self.damped_frequency),
            "damping_ratio": num(self.damping_ratio),
            "time_constant_s": num(self.time_constant),
            "moving": list(self.moving),
            "shape": {k: cplx(v) for k, v in self.shape.items()},
            "state_shape": {k: cplx(v) for k, v in self.state_shape.items()},
        }


@dataclass(frozen=True)
class ModalResult:
    """The modes of a model at one operating point."""

    modes: list[Mode]
    """Oscillatory modes by natural frequency, then non-oscillatory ones by ``|lam|``."""
    rigid: list[Mode]
    """Rigid-body modes (zero eigenvalues)."""
    eigenvalues: NDArray[np.complex128]
    """Every eigenvalue of ``A`` (1/s)."""
    linearization: Linearization

    @property
    def oscillatory(self) -> list[Mode]:
        return [m for m in self.modes if m.kind == OSCILLATORY]

    @property
    def frequencies(self) -> NDArray[np.float64]:
        """Undamped natural frequencies (Hz) of the oscillatory modes, ascending."""
        return np.array([m.frequency for m in self.oscillatory], dtype=np.float64)

    @property
    def damping_ratios(self) -> NDArray[np.float64]:
        return np.array([m.damping_ratio for m in self.oscillatory], dtype=np.float64)

    def __len__(self) -> int:
        """Number of modes, rigid-body modes included (a conjugate pair is one mode)."""
        return len(self.modes) + len(self.rigid)

    def table(self) -> str:
        """The modes as a text table: number, natural frequency, damping ratio (or the time
        constant of a non-oscillatory mode) and the DOFs that move."""
        lin = self.linearization
        lines = [f"operating point: t = {lin.time:g} s"]
        for name, code in lin.friction_modes.items():
            lines.append(f"  {name}: {_MODE_NAMES.get(code, str(code))}")
        lines.append(
            f"{len(lin.state_names)} states, {sum(lin.is_velocity)} of them velocities; "
            f"finite-difference error estimate {lin.fd_error:.1e}"
        )
        lines.append("")
        lines.append(f"{'mode':>4}  {'f_n (Hz)':>12}  {'zeta':>9}  {'f_d (Hz)':>12}  moving DOFs")
        for i, m in enumerate(self.modes, start=1):
            if m.kind == OSCILLATORY:
                lines.append(
                    f"{i:>4}  {m.frequency:>12.6g}  {m.damping_ratio:>9.4g}  "
                    f"{m.damped_frequency:>12.6g}  {m.describe_shape()}"
                )
            else:
                lines.append(
                    f"{i:>4}  {'-':>12}  {'-':>9}  {'-':>12}  non-oscillatory, time constant "
                    f"{m.time_constant:.4g} s: {m.describe_shape()}"
                )
        if not self.modes:
            lines.append("  (no oscillatory or decaying modes)")
        for m in self.rigid:
            lines.append(f"{'rigid':>4}  {m.describe_shape()}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        lin = self.linearization
        return {
            "time": lin.time,
            "friction_modes": {
                k: _MODE_NAMES.get(v, str(v)) for k, v in lin.friction_modes.items()
            },
            "states": lin.state_names,
            "is_velocity": lin.is_velocity,
            "fd_error": lin.fd_error,
            "modes": [m.to_dict() for m in self.modes],
            "rigid_modes": [m.to_dict() for m in self.rigid],
        }


def modes(
    model: Linearizable,
    t: float | None = None,
    *,
    zero_tol: float = 1e-8,
    move_threshold: float = 0.05,
) -> ModalResult:
    """Linearize `model` at the operating point (``t=None``: the initial state after the
    initial friction event iteration; else the state and friction modes at time `t` of a run
    from the start) and return its modes.

    `zero_tol`: eigenvalues with ``|lam| <= zero_tol * max|lam|`` are rigid-body modes.
    `move_threshold`: a DOF moves in a mode when its normalized ``|velocity| >`` this.
    Raises `drivefeel.SimulationError` if the run to `t` fails, `drivefeel.ModelError` for a
    bad `t`.
    """
    return analyse(model.linearize(t), zero_tol=zero_tol, move_threshold=move_threshold)


def analyse(
    lin: Linearization, *, zero_tol: float = 1e-8, move_threshold: float = 0.05
) -> ModalResult:
    """The modes of a linearization (see `modes`)."""
    n = lin.a.shape[0]
    if n == 0:
        return ModalResult([], [], np.zeros(0, dtype=np.complex128), lin)
    lam, vecs = np.linalg.eig(lin.a)
    scale = float(np.max(np.abs(lam)))
    zero = zero_tol * scale
    vel = np.asarray(lin.is_velocity, dtype=bool)
    osc: list[Mode] = []
    real: list[Mode] = []
    rigid: list[Mode] = []
    for k in range(n):
        lk = complex(lam[k])
        r = abs(lk)
        if r > zero and lk.imag < -zero:
            continue  # the conjugate of a listed mode
        v = vecs[:, k]
        shape, moving, state_shape = _shape(lin, v, vel, move_threshold)
        if r <= zero:
            rigid.append(Mode(RIGID, lk, None, None, None, None, shape, moving, state_shape))
        elif abs(lk.imag) <= zero:
            sigma = lk.real
            real.append(
                Mode(
                    REAL,
                    complex(sigma, 0.0),
                    None,
                    None,
                    None,
                    -1.0 / sigma,
                    shape,
                    moving,
                    state_shape,
                )
            )
        else:
            zeta = -lk.real / r
            tc = -1.0 / lk.real if lk.real != 0.0 else math.inf
            osc.append(
                Mode(
                    OSCILLATORY,
                    lk,
                    r / (2 * math.pi),
                    lk.imag / (2 * math.pi),
                    zeta,
                    tc,
                    shape,
                    moving,
                    state_shape,
                )
            )
    osc.sort(key=lambda m: abs(m.eigenvalue))
    real.sort(key=lambda m: abs(m.eigenvalue))
    return ModalResult(osc + real, rigid, lam.astype(np.complex128), lin)


def _shape(
    lin: Linearization, v: NDArray[np.complex128], vel: NDArray[np.bool_], threshold: float
) -> tuple[dict[str, complex], tuple[str, ...], dict[str, complex]]:
    """Per-DOF velocity amplitudes (largest 1, phase 0), the moving DOFs, and the scaled state
    vector."""
    u = lin.dof_map @ v[vel] if vel.any() else np.zeros(len(lin.dof_labels), dtype=complex)
    umax = float(np.max(np.abs(u))) if u.size else 0.0
    # scale by the largest velocity component, or by the largest state where no DOF moves
    ref = u if umax > 1e-12 * float(np.max(np.abs(v))) else v
    ref_k = int(np.argmax(np.abs(ref)))
    s = 1.0 / ref[ref_k]
    u = u * s
    if ref is v:
        u = np.zeros_like(u)
    w = v * s
    shape = {name: complex(_clean(c)) for name, c in zip(lin.dof_labels, u, strict=True)}
    # largest first; magnitudes equal to rounding keep the DOF order
    order = np.argsort(-np.round(np.abs(u), 9), kind="stable")
    moving = tuple(lin.dof_labels[j] for j in order if abs(u[j]) > threshold)
    state_shape = {name: complex(_clean(c)) for name, c in zip(lin.state_names, w, strict=True)}
    return shape, moving, state_shape


def _clean(c: complex) -> complex:
    """Drop rounding-level imaginary or real parts (a real mode's shape is real)."""
    re, im = c.real, c.imag
    m = abs(c)
    return complex(re if abs(re) > 1e-12 * m else 0.0, im if abs(im) > 1e-12 * m else 0.0)
