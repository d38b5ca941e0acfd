"""The confidence of fitted parameters (docs/fit.md, "Confidence"): standard errors, 95 %
intervals and correlations from the Jacobian of the scaled residuals at the solution, white
and corrected for each channel's autocorrelated residuals.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]


@dataclass
class Confidence:
    """Standard errors, 95 % intervals and correlations of the fitted quantities (unscaled).

    White (independent residuals of one variance): `cov = s^2 (J^T J)^-1` in the scaled
    variables, `s^2 = 2 cost / (m - n)`, mapped back by the scales. Corrected (reported as
    `std_error`, `ci95`): the sandwich `(J^T J)^-1 (sum_c s_c^2 tau_c J_c^T J_c) (J^T J)^-1`
    over the channels c, with each channel's own residual variance s_c^2 and tau_c its
    residuals' integrated autocorrelation time in samples (`_tau`): a channel of m_c points
    counts as m_c / tau_c independent ones, as the variance of a least-squares estimate on
    smooth sensitivities sees stationary correlated noise. Intervals: fitted +- t(0.975,
    dof) std_error, dof = m - n (white), m_eff - n (corrected)."""

    std_error: Array
    ci95: Array  # (n, 2): offsets from the fitted value
    std_error_white: Array
    ci95_white: Array
    correlation: Array
    s2: float
    points: int
    effective_points: float
    tau: list[float]
    rank: int


def confidence(jac: Array, r: Array, scales: Array, channels: Sequence[slice]) -> Confidence:
    """The confidence of the fitted quantities from the Jacobian `jac` (m x n, scaled
    variables) and the residuals `r` at the solution; `channels` slices `r` by channel."""
    from scipy.stats import t as student

    m, n = jac.shape
    s2 = float(r @ r) / max(m - n, 1)
    tau = [_tau(r[s]) for s in channels]
    a = jac.T @ jac
    rank = int(np.linalg.matrix_rank(a))
    a_inv = np.linalg.pinv(a)
    b = np.zeros((n, n))
    for s, k in zip(channels, tau, strict=True):
        jc, rc = jac[s], r[s]
        s2_c = float(rc @ rc) / max(rc.size * (1.0 - n / m), 1.0)
        b += s2_c * k * (jc.T @ jc)
    m_eff = float(sum((s.stop - s.start) / k for s, k in zip(channels, tau, strict=True)))
    found = []
    for cov_u, dof in ((s2 * a_inv, m - n), (a_inv @ b @ a_inv, m_eff - n)):
        cov = cov_u * np.outer(scales, scales)
        se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        if rank < n:
            se[:] = np.nan
        q = float(student.ppf(0.975, max(dof, 1.0)))
        found.append((cov, se, np.column_stack([-q * se, q * se])))
    (_, se_w, ci_w), (cov, se, ci) = found
    sd = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    return Confidence(se, ci, se_w, ci_w, corr, s2, m, m_eff, tau, rank)


def _tau(r: Array, c: float = 5.0) -> float:
    """Integrated autocorrelation time (samples) of one channel's residuals: 1 + 2 sum of
    the autocorrelations rho_k for k <= K, K the first lag with K >= c tau(K) (Sokal's
    window); at least 1 (white noise gives 1: no correction below independence)."""
    d = r - r.mean()
    k = d.size
    if k < 4 or not np.any(d):
        return 1.0
    f = np.fft.rfft(d, n=2 * k)
    acf = np.fft.irfft(f * np.conj(f))[:k]
    rho = acf / acf[0]
    taus = 2.0 * np.cumsum(rho) - 1.0
    lags = np.arange(k)
    stop = np.nonzero(lags >= c * taus)[0]
    tau = float(taus[stop[0]] if stop.size else taus[-1])
    return max(tau, 1.0)
