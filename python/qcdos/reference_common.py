"""Arithmetic shared by the NumPy reference models (:mod:`qcdos.reference`,
:mod:`qcdos.reference_unquantized`): the paper's uniform quantizer and the
matrix-vector product in the order the bit-level contract fixes.

Written from the paper's equations alone, like the models themselves: NumPy
only, never ``qcdos._core``.
"""

from __future__ import annotations

import numbers

import numpy as np

from .errors import ConfigError

__all__ = ["quantizer_index", "quantize", "matvec", "check_R", "MAX_R"]

#: Largest quantizer range: thresholds (2m+1) must be exact in float32.
MAX_R = (1 << 23) - 1


# --------------------------------------------------------------------------
# Quantizer
# --------------------------------------------------------------------------

def check_R(R) -> int:
    """R as an int after checking it is an integer in [1, MAX_R] (an integral float is accepted).

    Raises
    ------
    ConfigError
        If R is not an integer in that range.
    """
    if isinstance(R, bool):
        raise ConfigError("R", f"expected an integer >= 1, got {R!r}")
    if not isinstance(R, numbers.Integral):
        if isinstance(R, numbers.Real) and float(R).is_integer():
            R = int(R)
        else:
            raise ConfigError("R", f"expected an integer >= 1, got {R!r}")
    R = int(R)
    if R < 1 or R > MAX_R:
        raise ConfigError("R", f"expected an integer in [1, 2^23 - 1], got {R!r}")
    return R


def quantize(chi: np.ndarray, R: int, sigma) -> tuple[np.ndarray, np.ndarray]:
    """Indices and overflow flags of ``chi`` (float array, any shape).

    All arithmetic happens in ``chi.dtype``; ``sigma`` must already be a
    scalar of that dtype.
    """
    dt = chi.dtype.type
    mag = np.abs(chi)  # NaN stays NaN, -0.0 becomes 0.0
    negative = np.signbit(chi)  # the sign bit decides, also for -0.0 and -NaN
    range_ = dt(2 * R + 1) * sigma
    # NaN compares false with everything: "not <=" flags it as overflow.
    overflow = ~(mag <= range_)

    # Candidate index m = floor((|chi|/sigma + 1)/2). The division may
    # overflow to Inf (|chi| = 1e308, sigma < 1) and NaN propagates; both are
    # harmless because the candidate is clipped to [1, R] before any cast.
    with np.errstate(over="ignore", invalid="ignore"):
        t = np.floor((mag / sigma + dt(1)) / dt(2))
    t = np.where(np.isnan(t), dt(R), t)
    m = np.clip(t, dt(1), dt(R)).astype(np.int64)

    # The candidate can be one off because |chi|/sigma is rounded: correct it
    # against thresholds computed exactly as the definition writes them,
    # float(2m-1)*sigma and float(2m+1)*sigma, so that values on a boundary
    # land in the paper's half-open interval [(2m-1)sigma, (2m+1)sigma).
    # NaN fails every comparison and keeps m = R.
    while True:
        down = (m > 1) & (mag < (2 * m - 1).astype(chi.dtype) * sigma)
        if not down.any():
            break
        m = m - down
    while True:
        up = (m < R) & (mag >= (2 * m + 1).astype(chi.dtype) * sigma)
        if not up.any():
            break
        m = m + up

    m = np.where(mag < sigma, 0, m)  # dead zone |chi| < sigma (NaN is not in it)
    z = np.where(negative, -m, m).astype(np.int32)
    return z, overflow


def quantizer_index(chi, R, sigma):
    """Index z of the paper's uniform quantizer, q_R(chi) = 2 sigma z.

    Implements eq. (quantizer) component-wise:

    * ``z = 0`` for ``|chi| < sigma``;
    * ``z = m`` for ``(2m-1) sigma <= |chi| < (2m+1) sigma``, ``m = 1..R``;
    * ``z = R`` for ``|chi| >= (2R+1) sigma``;
    * odd symmetric, with the sign taken from the sign bit: ``-0.0 -> 0``,
      ``+NaN -> +R``, ``-NaN -> -R``, ``+-Inf -> +-R``.

    Parameters
    ----------
    chi : array_like of float
        Values to quantize. float32 input is quantized in float32 (thresholds
        computed in float32); anything else is converted to float64.
    R : int
        Quantizer range, 1 <= R <= 2**23 - 1.
    sigma : float
        Quantizer step parameter, finite and > 0 (rounded to the working
        dtype before use).

    Returns
    -------
    z : ndarray of int32 or numpy.int32
        Indices in [-R, R], same shape as ``chi`` (a scalar for scalar input).

    Raises
    ------
    ConfigError
        If R or sigma is invalid.

    Notes
    -----
    Thresholds are ``float(2m-1) * sigma`` and ``float(2m+1) * sigma`` in the
    working dtype, so a value exactly on a threshold gets the upper index. No
    float-to-int conversion ever sees NaN, Inf or an out-of-range value: the
    candidate index is clipped to [1, R] first.
    """
    R = check_R(R)
    arr = np.asarray(chi)
    if arr.dtype != np.float32:
        arr = arr.astype(np.float64)
    dt = arr.dtype.type
    if isinstance(sigma, bool) or not isinstance(sigma, numbers.Real):
        raise ConfigError("sigma", f"expected a real number, got {sigma!r}")
    with np.errstate(over="ignore"):
        s = dt(sigma)
    if not (np.isfinite(s) and s > 0):
        raise ConfigError("sigma", f"must be finite and > 0 in {arr.dtype}, got {sigma!r}")
    with np.errstate(over="ignore"):
        if not np.isfinite(dt(2 * R + 1) * s):
            raise ConfigError("sigma", f"(2R+1)*sigma overflows {arr.dtype}")
    z, _ = quantize(np.atleast_1d(arr), R, s)
    return z.reshape(arr.shape)[()] if arr.ndim == 0 else z.reshape(arr.shape)


# --------------------------------------------------------------------------
# Matrix-vector products
# --------------------------------------------------------------------------

def matvec(M: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``M @ x_i`` for every agent i, with X stored component-major, shape (cols, N).

    Sums over the columns of M in ascending order, one rounded product at a
    time, so that the result is the same as a plain C loop
    ``s = M[r,0]*x[0]; s += M[r,1]*x[1]; ...`` (with contraction off).
    Component-major storage keeps every operand a contiguous length-N vector.
    """
    out = M[:, 0:1] * X[0]
    for c in range(1, M.shape[1]):
        out += M[:, c:c + 1] * X[c]
    return out
