"""Track initiation: state and honest covariance of a new track from its first fixes.

The first ``n`` fixes ``(t_k, z_k)`` of a contact are fitted per axis by least squares with a
straight line ``p(t) = p_n + u (t - t_n)`` (``A = [1, t_k - t_n]``), which gives the position
``p_hat`` at the last fix and the velocity ``u_hat`` with the Gaussian covariance
``sigma^2 (A^T A)^-1`` per axis (the axes independent): ``var_p``, ``cov_pu``, ``var_u``.

The IMM's state is polar, ``[x, y, theta, v]``, and from three fixes the velocity is often
barely resolved (2 m noise, 1 s apart: 1.41 m/s per axis), so the linearised map
``d(theta, v) / du`` badly understates the spread (over 2,000 starts at 1.5 m/s its NEES
averages 7.5, 14 % above the chi-square 99 % point). Instead the fixes' noise is propagated
through the polar map exactly, as a Bayesian posterior (docs/tracking.md, "Initiation"):

* prior: heading uniform on the circle, speed uniform on [0, inf) (flat in (theta, v), not
  in the velocity plane, which would favour fast targets);
* likelihood of the fit: ``u_hat ~ N(u, var_u I)``, so in the frame of ``u_hat``
  (``R = |u_hat|``, ``theta' = theta - atan2(u_hat)``) the posterior density is::

      p(v, theta' | u_hat)  ~  exp(-(v^2 + R^2 - 2 v R cos theta') / (2 var_u)),  v >= 0

  i.e. the speed has the Rice likelihood and, given v, theta' is von Mises with
  ``kappa = v R / var_u``;
* moments by quadrature (Gauss-Legendre in v over ``[max(0, R - 8 s), R + 8 s]``, and in
  theta' over ``[-a, a]``, ``a = min(pi, 10 / sqrt(kappa))``, ``s = sqrt(var_u)``):
  ``v_0 = E[v]``, ``var v``, ``var theta' = E[theta'^2]`` (the mean of theta' is 0 by
  symmetry, so ``theta_0 = atan2(u_hat)``; ``cov(theta, v) = 0``), and the posterior mean and
  covariance of the velocity ``u = v (cos theta', sin theta')``;
* the position follows from ``p | u ~ N(p_hat + g (u - u_hat), (var_p - g^2 var_u) I)``,
  ``g = cov_pu / var_u``::

      E[p]          = p_hat + g (E[u] - u_hat)
      cov(p)        = (var_p - g^2 var_u) I + g^2 cov(u)
      cov(p, theta) = g cov(u, theta),   cov(p, v) = g cov(u, v)

With targets drawn from that prior the claimed covariance is calibrated on average; over
6,000 starts per noise level at 0.5 to 5 m/s the NEES averages 3.86 to 3.96, with 1.7 %
(1 m), 2.4 % (2 m) and 2.9 % (3 m) above the 99 % point: the posterior's tails are heavier
than a Gaussian's (docs/tracking.md, "Initiation"). It stays overconfident for
targets much slower than the velocity noise (below about 0.5 var_u^(1/2)), whose heading is
uniform while the posterior still expects a moderate speed.

All arithmetic is elementwise on scalars and small fixed grids (no BLAS call).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.polynomial.legendre import leggauss
from numpy.typing import ArrayLike, NDArray
from scipy.special import i0e

FloatArray = NDArray[np.float64]

__all__ = ["PolarPosterior", "least_squares_init", "polar_posterior"]

#: Gauss-Legendre nodes and weights on [-1, 1]: 48 in speed, 48 in heading per speed node.
_XV, _WV = leggauss(48)
_XT, _WT = leggauss(48)


class PolarPosterior:
    """Posterior moments of the velocity in the frame of ``u_hat`` (see the module docstring).

    Attributes:
        mean_par: ``E[u_par]`` (m/s), the posterior mean along ``u_hat`` (``E[u_perp] = 0``).
        var_par: ``var(u_par)`` (m^2/s^2).
        var_perp: ``var(u_perp)`` (m^2/s^2) (``cov(u_par, u_perp) = 0``).
        mean_v: ``E[v]`` (m/s).
        var_v: ``var(v)`` (m^2/s^2).
        var_theta: ``E[theta'^2]`` (rad^2).
        cov_perp_theta: ``cov(u_perp, theta')`` (m/s rad).
        cov_par_v: ``cov(u_par, v)`` (m^2/s^2).
    """

    __slots__ = ("cov_par_v", "cov_perp_theta", "mean_par", "mean_v", "var_par", "var_perp", "var_theta", "var_v")

    def __init__(self, **values: float) -> None:
        for k, v in values.items():
            setattr(self, k, v)


def polar_posterior(speed: float, var_u: float) -> PolarPosterior:
    """Posterior moments of ``(u_par, u_perp, theta', v)`` for ``|u_hat| = speed`` (m/s) and the
    velocity variance ``var_u`` (m^2/s^2) per axis, > 0; see the module docstring."""
    s = math.sqrt(var_u)
    lo, hi = max(0.0, speed - 8.0 * s), speed + 8.0 * s
    v = 0.5 * (hi - lo) * _XV + 0.5 * (hi + lo)
    kappa = v * (speed / var_u)
    # Marginal of v: exp(-(v^2 + R^2) / 2 var_u) 2 pi I0(kappa) = 2 pi exp(-(v - R)^2 / 2 var_u) i0e(kappa).
    log_pv = -((v - speed) ** 2) / (2.0 * var_u) + np.log(i0e(kappa))
    pv = np.exp(log_pv - log_pv.max()) * (0.5 * (hi - lo) * _WV)
    pv /= pv.sum()
    half = np.minimum(math.pi, 10.0 / np.sqrt(np.maximum(kappa, 1e-300)))
    th = half[:, None] * _XT[None, :]
    # von Mises weights of theta' given v (each row normalised), times the weight of v.
    w = np.exp(kappa[:, None] * (np.cos(th) - 1.0)) * (half[:, None] * _WT[None, :])
    w *= (pv / w.sum(axis=1))[:, None]
    vv = np.broadcast_to(v[:, None], th.shape)
    u_par = vv * np.cos(th)
    u_perp = vv * np.sin(th)
    mean_par = float((w * u_par).sum())
    w_v = w.sum(axis=1)
    mean_v = float((w_v * v).sum())
    return PolarPosterior(
        mean_par=mean_par,
        var_par=max(float((w * u_par * u_par).sum()) - mean_par**2, 0.0),
        var_perp=float((w * u_perp * u_perp).sum()),
        mean_v=mean_v,
        var_v=max(float((w_v * v * v).sum()) - mean_v**2, 0.0),
        var_theta=float((w * th * th).sum()),
        cov_perp_theta=float((w * u_perp * th).sum()),
        cov_par_v=float((w * u_par * vv).sum()) - mean_par * mean_v,
    )


def least_squares_init(
    times: ArrayLike, positions: ArrayLike, sigma: float, inflation: float = 1.0
) -> tuple[FloatArray, FloatArray]:
    """Initial state and covariance of a track from its first fixes (straight-line fit).

    See the module docstring for the posterior. The 2 x 2 normal matrix
    ``A^T A = [[n, S1], [S1, S2]]`` (``S1 = sum tau_k``, ``S2 = sum tau_k^2``,
    ``tau_k = t_k - t_n``) is inverted in closed form; ``c = sigma^2 (A^T A)^-1`` gives
    ``var_p = c_00``, ``cov_pu = c_01``, ``var_u = c_11`` per axis. The result is symmetric
    positive definite.

    Args:
        times: fix times (s), shape (n,), n >= 2, strictly increasing.
        positions: fixes [x, y] (m), shape (n, 2).
        sigma: fix standard deviation per axis (m), > 0.
        inflation: factor (>= 1) on the heading and speed variances, applied as
            ``P0 <- D P0 D`` with ``D = diag(1, 1, sqrt(inflation), sqrt(inflation))`` (so their
            covariances with the position scale by ``sqrt(inflation)`` and ``P0`` stays
            positive definite). The posterior's moments are exact, but the errors of a 3-fix
            start have heavier tails than a Gaussian with those moments (docs/tracking.md,
            "Initiation"); 1 keeps the moments, 1.5 brings the share above the chi-square
            99 % point to at most 2 % at 1-3 m noise.

    Returns:
        ``(x0, P0)`` of shapes (4,) and (4, 4) for the state ``[x, y, theta, v]`` at ``t_n``.
    """
    t = np.asarray(times, dtype=float)
    z = np.asarray(positions, dtype=float)
    if t.ndim != 1 or t.size < 2 or z.shape != (t.size, 2):
        raise ValueError(f"need n >= 2 times (n,) and positions (n, 2), got {t.shape} and {z.shape}")
    if np.any(np.diff(t) <= 0.0):
        raise ValueError("fix times must be strictly increasing")
    if not (isinstance(sigma, (int, float, np.floating)) and math.isfinite(sigma) and sigma > 0.0):
        raise ValueError(f"sigma must be a finite number > 0, got {sigma!r}")
    if not (isinstance(inflation, (int, float, np.floating)) and math.isfinite(inflation) and inflation >= 1.0):
        raise ValueError(f"inflation must be a finite number >= 1, got {inflation!r}")
    tau = t - t[-1]
    n, s1, s2 = float(t.size), float(tau.sum()), float((tau * tau).sum())
    det = n * s2 - s1 * s1
    # (A^T A)^-1 = [[s2, -s1], [-s1, n]] / det; coefficients (A^T A)^-1 A^T z per axis.
    sz = z.sum(axis=0)
    stz = (tau[:, None] * z).sum(axis=0)
    p = (s2 * sz - s1 * stz) / det
    u = (n * stz - s1 * sz) / det
    var_p = sigma * sigma * s2 / det
    cov_pu = -sigma * sigma * s1 / det
    var_u = sigma * sigma * n / det
    speed = math.hypot(float(u[0]), float(u[1]))
    theta = math.atan2(float(u[1]), float(u[0])) if speed > 0.0 else 0.0
    post = polar_posterior(speed, var_u)
    ct, st = math.cos(theta), math.sin(theta)
    e_par = np.array([ct, st])
    e_perp = np.array([-st, ct])
    g = cov_pu / var_u
    pos = p + (g * (post.mean_par - speed)) * e_par
    cov_u = post.var_par * np.outer(e_par, e_par) + post.var_perp * np.outer(e_perp, e_perp)
    p0 = np.zeros((4, 4))
    p0[:2, :2] = (var_p - g * g * var_u) * np.eye(2) + (g * g) * cov_u
    p0[:2, 2] = p0[2, :2] = (g * post.cov_perp_theta) * e_perp
    p0[:2, 3] = p0[3, :2] = (g * post.cov_par_v) * e_par
    p0[2, 2] = post.var_theta
    p0[3, 3] = post.var_v
    if inflation != 1.0:
        d = np.array([1.0, 1.0, math.sqrt(inflation), math.sqrt(inflation)])
        p0 *= d[:, None] * d[None, :]
    return np.array([pos[0], pos[1], theta, post.mean_v]), p0
