r"""Linear least squares with honest 1-sigma uncertainties, for models linear in their parameters.

:math:`\hat\theta=\arg\min\lVert W(A\theta-y)\rVert^2` (row weights ``W``), optionally with Gaussian
priors :math:`\theta_k\sim N(\mu_k,\sigma_k^2)` or linear prior rows :math:`c^T\theta\sim N(\mu,\sigma^2)`
appended as pseudo-measurements. The covariance is :math:`\hat s^2 (A^TW^2A)^{-1}` scaled by the
residual's integrated autocorrelation time :math:`\tau_{int}=1+2\sum_k\rho_k` (summed until
:math:`\rho_k` first drops below zero; A. Sokal, "Monte Carlo methods in statistical mechanics",
1997, section 3): smoothed, 500 Hz residuals are far from independent, and without the factor the
uncertainties would be optimistic by :math:`\sqrt{\tau_{int}}`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class LinearFit:
    """Result of :func:`fit_linear`: estimates, 1-sigma uncertainties, covariance and diagnostics."""

    names: tuple[str, ...]
    theta: np.ndarray
    sigma: np.ndarray
    cov: np.ndarray = field(repr=False)
    residual: np.ndarray = field(repr=False)  # (n,) unweighted, data rows only
    rms: float = 0.0
    r2: float = 0.0  # 1 - SS_res / SS_tot of the data rows
    tau_int: float = 1.0  # samples
    n: int = 0
    condition: float = 0.0  # of the weighted, column-scaled regressor matrix

    def value(self, name: str) -> float:
        return float(self.theta[self.names.index(name)])

    def std(self, name: str) -> float:
        return float(self.sigma[self.names.index(name)])

    def as_dict(self) -> dict:
        return {"parameters": {n: {"value": float(v), "sigma": float(s)} for n, v, s in
                               zip(self.names, self.theta, self.sigma)},
                "rms_residual": self.rms, "r2": self.r2, "samples": self.n, "tau_int_samples": self.tau_int,
                "condition_number": self.condition}


def integrated_autocorrelation(r: np.ndarray, max_lag: int = 2000) -> float:
    """:math:`\\tau_{int}` [samples] of a residual series (>= 1)."""
    r = np.asarray(r, dtype=float) - np.mean(r)
    n = len(r)
    if n < 4 or not np.any(r):
        return 1.0
    m = min(max_lag, n // 4)
    f = np.fft.rfft(r, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[: m + 1]
    acf /= acf[0]
    neg = np.nonzero(acf[1:] < 0)[0]
    stop = neg[0] + 1 if neg.size else m + 1
    return float(max(1.0, 1.0 + 2.0 * np.sum(acf[1:stop])))


def fit_linear(A: np.ndarray, y: np.ndarray, names: tuple[str, ...], weights: np.ndarray | None = None,
               prior_rows: list[tuple[np.ndarray, float, float]] = ()) -> LinearFit:
    """Weighted linear least squares with prior rows ``(c, mean, sigma)`` (see module docstring).

    Parameters
    ----------
    A : ndarray, shape (n, p)
        Regressors (one column per parameter).
    y : ndarray, shape (n,)
        Measurements.
    names : tuple of str
        Parameter names, one per column.
    weights : ndarray, shape (n,), optional
        Row weights (1 / noise standard deviation); default 1.
    prior_rows : list of (c (p,), mean, sigma)
        Pseudo-measurements :math:`c^T\\theta = \\text{mean} \\pm \\text{sigma}`.
    """
    A = np.asarray(A, dtype=float)
    y = np.asarray(y, dtype=float)
    w = np.ones(len(y)) if weights is None else np.asarray(weights, dtype=float)
    Aw, yw = A * w[:, None], y * w
    n, k = A.shape
    if n == 0:
        raise ValueError(f"no samples to fit {', '.join(names)}")
    scale = np.linalg.norm(Aw, axis=0)
    scale[scale == 0] = 1.0

    def solve(M, b):
        return np.linalg.lstsq(M / scale, b, rcond=None)[0] / scale

    # pass 1: data only -> noise level s and correlation time tau of the weighted residual
    theta = solve(Aw, yw)
    r1 = Aw @ theta - yw
    s2 = float(np.sum(r1 ** 2) / max(n - k, 1))
    tau = integrated_autocorrelation(r1)
    # pass 2: data rows with variance s^2 tau, prior rows with their own sigma
    sd = np.sqrt(s2 * tau) if s2 > 0 else 1.0
    M, b = Aw / sd, yw / sd
    if prior_rows:
        M = np.vstack([M] + [np.asarray(c, float)[None, :] / sg for c, _, sg in prior_rows])
        b = np.concatenate([b, [m / sg for _, m, sg in prior_rows]])
    theta = solve(M, b)
    Ms = M / scale
    cov = np.linalg.pinv(Ms.T @ Ms) / np.outer(scale, scale)
    res = A @ theta - y
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return LinearFit(names=tuple(names), theta=theta, sigma=np.sqrt(np.maximum(np.diag(cov), 0.0)), cov=cov,
                     residual=res, rms=float(np.sqrt(np.mean(res ** 2))),
                     r2=float(1.0 - np.sum(res ** 2) / ss_tot) if ss_tot > 0 else 0.0, tau_int=tau, n=n,
                     condition=float(np.linalg.cond(Ms)))
