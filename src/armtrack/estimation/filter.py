"""Kalman filter steps as pure functions: ``predict(state, ...) -> Gaussian``, ``update(...) -> Update``.

Two equivalent updates. :func:`update` is the textbook form with the Joseph covariance update,
for few measurements. :func:`information_update` is the form the tracker uses: with about a hundred
scalar measurements per level and an 8-dimensional state, it solves an 8x8 system instead of a
100x100 one. Its covariance ``(P^-1 + H^T W H)^-1`` is the inverse of a positive definite matrix
plus a positive semi-definite one, so it stays positive definite and symmetric by construction,
the property the Joseph form buys the textbook update.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import LinAlgError, cho_factor, cho_solve
from scipy.linalg.lapack import dpotrf, dpotrs

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Gaussian:
    """A state estimate: ``mean`` (n,) and ``cov`` (n, n)."""

    mean: FloatArray
    cov: FloatArray


@dataclass(frozen=True, eq=False)
class Update:
    """The result of an update.

    Attributes
    ----------
    state : Gaussian
        The posterior.
    innovation : (m,) array
        ``z - H x_prior`` (the residual before the update).
    nis : float
        Normalised innovation squared, ``innovation^T S^-1 innovation``.
    ok : bool
        False when the update was singular; ``state`` is then the prior.
    """

    state: Gaussian
    innovation: FloatArray
    nis: float
    ok: bool = True


def symmetrise(matrix: FloatArray) -> FloatArray:
    out: FloatArray = 0.5 * (matrix + matrix.T)
    return out


def predict(state: Gaussian, transition: FloatArray, process_cov: FloatArray) -> Gaussian:
    """``x' = F x``, ``P' = F P F^T + Q``."""
    mean = transition @ state.mean
    cov = symmetrise(transition @ state.cov @ transition.T + process_cov)
    return Gaussian(mean, cov)


def update(state: Gaussian, z: FloatArray, h: FloatArray, r_cov: FloatArray) -> Update:
    """Linear Kalman update with measurement ``z = H x + v``, ``v ~ N(0, R)``.

    Uses a Cholesky factor of the innovation covariance and the Joseph form
    ``(I - K H) P (I - K H)^T + K R K^T``, which stays positive semi-definite under rounding.
    """
    innovation = z - h @ state.mean
    s = symmetrise(h @ state.cov @ h.T + r_cov)
    try:
        factor = cho_factor(s, lower=True)
    except LinAlgError:
        return Update(state, innovation, float("nan"), ok=False)
    gain = cho_solve(factor, h @ state.cov).T  # K = P H^T S^-1
    mean = state.mean + gain @ innovation
    ikh = np.eye(len(mean)) - gain @ h
    cov = symmetrise(ikh @ state.cov @ ikh.T + gain @ r_cov @ gain.T)
    nis = float(innovation @ cho_solve(factor, innovation))
    return Update(Gaussian(mean, cov), innovation, nis)


def information_update(
    prior: Gaussian,
    z: FloatArray,
    h: FloatArray,
    weights: FloatArray,
    *,
    linearised_at: FloatArray | None = None,
) -> Update:
    """Kalman update in information form for many independent scalar measurements.

    Parameters
    ----------
    prior : Gaussian
    z : (m,) array
        Residuals at the linearisation point ``x_i`` (``y - h(x_i)``).
    h : (m, n) array
        Measurement Jacobian at ``x_i``.
    weights : (m,) array
        Inverse measurement variances (0 drops a measurement).
    linearised_at : (n,) array or None
        ``x_i``; the prior mean when None. Passing the previous iterate gives the iterated EKF
        (Gauss-Newton on the posterior).

    Returns
    -------
    Update
        ``innovation`` is ``z + H (x_i - x_prior)``, the residual referred to the prior mean;
        ``nis`` is its normalised square under ``S = H P H^T + W^-1`` (by the matrix inversion lemma).
    """
    n = len(prior.mean)
    x_i = prior.mean if linearised_at is None else linearised_at
    z_prior = z + h @ (x_i - prior.mean)
    if not (
        np.isfinite(z_prior).all()
        and np.isfinite(h).all()
        and np.isfinite(weights).all()
        and np.isfinite(prior.cov).all()
    ):
        return Update(prior, z_prior, float("nan"), ok=False)
    try:
        eye = np.eye(n)
        info = _cho_solve_lower(_cho_lower(prior.cov), eye)
        hw = h.T * weights  # (n, m)
        info_post = symmetrise(info + hw @ h)
        post_factor = _cho_lower(info_post)
    except LinAlgError:
        return Update(prior, z_prior, float("nan"), ok=False)
    b = hw @ z_prior
    delta = _cho_solve_lower(post_factor, b)
    cov = symmetrise(_cho_solve_lower(post_factor, eye))
    # z^T S^-1 z = z^T W z - b^T (P^-1 + H^T W H)^-1 b  (matrix inversion lemma)
    nis = float(z_prior @ (weights * z_prior) - b @ delta)
    return Update(Gaussian(prior.mean + delta, cov), z_prior, nis)


# LAPACK's Cholesky factor and solve called as SciPy's cho_factor and cho_solve call them, without
# their checks and batching wrappers (tens of microseconds a call, several calls a frame); the
# inputs are checked finite by the caller
def _cho_lower(a: FloatArray) -> FloatArray:
    """The lower Cholesky factor of a symmetric positive definite ``a`` (upper triangle left as
    is); LinAlgError where ``a`` is not positive definite."""
    c, info = dpotrf(a, lower=1, clean=0)
    if info > 0:
        raise LinAlgError(f"{info}-th leading minor of the array is not positive definite")
    if info < 0:
        raise ValueError(f"illegal value in the {-info}-th argument of dpotrf")
    factor: FloatArray = c
    return factor


def _cho_solve_lower(factor: FloatArray, b: FloatArray) -> FloatArray:
    """``x`` with ``a x = b``, given :func:`_cho_lower` of ``a``."""
    x, info = dpotrs(factor, b, lower=1)
    if info != 0:
        raise ValueError(f"illegal value in the {-info}-th argument of dpotrs")
    out: FloatArray = x
    return out
