"""Small linear-algebra helpers of the design calculator.

``||.||`` is the induced 2-norm (spectral norm) and ``||.||_inf`` the induced
infinity-norm (maximum absolute row sum), as in the paper's notation section.
"""

from __future__ import annotations

# SciPy is imported inside the functions that use it, so that `import qcdos.design` stays cheap.

import numpy as np

from .._util import real_matrix

__all__ = ["spectral_radius", "norm2", "norm_inf", "as_matrix", "unique_sorted", "pbh_failures", "float_power"]


def spectral_radius(M) -> float:
    """rho(M), the largest eigenvalue modulus (0 for an empty matrix)."""
    M = np.atleast_2d(np.asarray(M, dtype=np.float64))
    if M.size == 0:
        return 0.0
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def norm2(M) -> float:
    """||M||, the induced 2-norm (largest singular value; 0 for an empty matrix)."""
    M = np.atleast_2d(np.asarray(M))
    return float(np.linalg.norm(M, 2)) if M.size else 0.0


def norm_inf(M) -> float:
    """||M||_inf, the largest absolute row sum (dense or sparse; 0 for an empty matrix)."""
    import scipy.sparse as sp
    if sp.issparse(M):
        return float(abs(M).sum(axis=1).max()) if M.shape[0] else 0.0
    M = np.atleast_2d(np.asarray(M))
    return float(np.abs(M).sum(axis=1).max()) if M.size else 0.0


def as_matrix(name: str, value) -> np.ndarray:
    """Finite float64 2-D matrix of any shape (the Scenario's converter); ``ConfigError(name)`` otherwise."""
    return real_matrix(name, value, (None, None))


def unique_sorted(values: np.ndarray, rtol: float = 1e-10) -> np.ndarray:
    """Distinct values (within rtol of the largest); J_i repeats for repeated lambda_i."""
    out: list[float] = []
    scale = max(1.0, float(np.max(np.abs(values)))) if values.size else 1.0
    for v in np.sort(values):
        if not out or abs(v - out[-1]) > rtol * scale:
            out.append(float(v))
    return np.array(out)


def pbh_failures(A: np.ndarray, X: np.ndarray, side: str, only_unstable: bool) -> list[complex]:
    """Eigenvalues of A failing the PBH rank test ([A - lam I, X] or [A - lam I; X]).

    Parameters
    ----------
    A : ndarray, shape (n, n)
    X : ndarray
        B (``side="right"``: controllability) or C (``side="below"``: observability).
    side : {"right", "below"}
    only_unstable : bool
        Test only eigenvalues with ``|lam| >= 1`` (stabilizability / detectability).

    Returns
    -------
    list of complex
        The failing eigenvalues (empty: the pair passes).
    """
    n = A.shape[0]
    bad = []
    for lam in np.linalg.eigvals(A):
        if only_unstable and abs(lam) < 1 - 1e-12:
            continue
        Mx = np.hstack([A - lam * np.eye(n), X]) if side == "right" else np.vstack([A - lam * np.eye(n), X])
        sv = np.linalg.svd(Mx, compute_uv=False)
        if np.sum(sv > 1e-9 * max(1.0, sv[0])) < n:
            bad.append(complex(lam))
    return bad


def float_power(base: float, exponent: float) -> float:
    """``base ** exponent`` for base > 0, inf where the float range ends (Python's
    ``**`` raises OverflowError there, which is not the ValueError of bad input:
    a bound that large is simply infinite)."""
    try:
        return base ** exponent
    except OverflowError:
        return float("inf")
