"""Laplacian spectra of the (undirected, connected) communication graph (Section II).

lambda_2 (algebraic connectivity) and lambda_N (largest eigenvalue) decide the
consensus gain and the blocks J_i = A - lambda_i B K of J; every eigenvalue
lambda_2..lambda_N gives one block.
"""

from __future__ import annotations

# SciPy is imported inside the functions that use it, so that `import qcdos.design` stays cheap.

import math
import warnings

import numpy as np

from ..errors import ConfigError, DesignError
from .linalg import as_matrix

__all__ = ["laplacian_eigenvalues", "laplacian_extremes", "DENSE_EIGEN_LIMIT"]

#: Above this many agents a sparse Laplacian is not diagonalised densely: the
#: gain design needs only lambda_2 and lambda_N (You & Xie's gain stabilises
#: A - lambda B K for every lambda in [lambda_2, lambda_N]).
DENSE_EIGEN_LIMIT = 2000


def _weights_text(L) -> str:
    """The range of the edge weights (off-diagonal magnitudes) for error messages."""
    import scipy.sparse as sp
    off = abs(sp.csr_matrix(L) - sp.diags(L.diagonal())) if sp.issparse(L) else np.abs(L - np.diag(np.diag(L)))
    vals = off.data if sp.issparse(off) else off[off != 0]
    vals = vals[vals != 0]
    if vals.size == 0:
        return "no edges"
    return f"edge weights from {float(vals.min()):.3g} to {float(vals.max()):.3g}"


def _refuse_unresolvable_spectrum(L, lam_small: float, lam_large: float, scale: float) -> None:
    """ConfigError when the computed spectrum of a Laplacian says nothing true.

    Two failures of double precision are told apart from a disconnected graph
    (decided on the sparsity pattern, not on the computed lambda_2): eigenvalues
    beyond the float range (edge weights near 1e308), and a connected graph
    whose lambda_2 is below the threshold 1e-10 max|L_ij| at which a computed
    lambda_2 (absolute error about N eps max|L_ij|) is taken as zero.
    """
    import scipy.sparse as sp
    import scipy.sparse.csgraph as csgraph

    if not (math.isfinite(lam_small) and math.isfinite(lam_large)):
        raise ConfigError("laplacian", f"the Laplacian's eigenvalues overflow double precision ({_weights_text(L)}; "
                          f"largest |L_ij| = {scale:.3g}): use smaller edge weights")
    if lam_small <= 1e-10 * scale:
        pattern = sp.csr_matrix(L) if sp.issparse(L) else sp.csr_matrix(np.asarray(L) != 0)
        if csgraph.connected_components(pattern, directed=False)[0] == 1:
            raise ConfigError("laplacian", f"the graph is connected, but its computed lambda_2 = {lam_small:.3g} "
                              f"is below 1e-10 max|L_ij| = {1e-10 * scale:.3g} ({_weights_text(L)}), where "
                              "double-precision eigenvalues (absolute error about N eps max|L_ij|) no longer "
                              "tell a weakly connected graph from a disconnected one; use edge weights that span "
                              "fewer orders of magnitude")
        raise ConfigError("laplacian", "the graph is disconnected (lambda_2 = 0); the paper needs a connected graph")


def laplacian_eigenvalues(laplacian) -> np.ndarray:
    """Sorted eigenvalues 0 = lambda_1 <= lambda_2 <= ... <= lambda_N of a symmetric Laplacian.

    Raises
    ------
    ConfigError
        If the matrix is not square/symmetric (the paper's graph is undirected),
        the graph is disconnected (lambda_2 = 0), or its spectrum is not
        computable in double precision (eigenvalues overflow, or lambda_2 of a
        connected graph is below the eigensolver's accuracy because the edge
        weights span too many orders of magnitude).
    """
    import scipy.sparse as sp
    L = laplacian.toarray() if sp.issparse(laplacian) else as_matrix("laplacian", laplacian)
    L = np.asarray(L, dtype=np.float64)
    if L.shape[0] != L.shape[1] or L.shape[0] < 2:
        raise ConfigError("laplacian", f"expected a square matrix with N >= 2, got shape {L.shape}")
    scale = max(1.0, float(np.abs(L).max()))
    if not np.allclose(L, L.T, rtol=0, atol=1e-12 * scale):
        raise ConfigError("laplacian", "must be symmetric: the paper's graph is undirected "
                          "(a directed graph is outside Sections II-IV)")
    if np.any(np.abs(L.sum(axis=1)) > 1e-9 * scale):
        raise ConfigError("laplacian", "row sums must be zero (L = D - A_G)")
    lam = np.sort(np.linalg.eigvalsh(L))
    lam[0] = 0.0  # exactly: the all-ones vector is in the kernel by the row-sum check
    _refuse_unresolvable_spectrum(L, float(lam[1]), float(lam[-1]), scale)
    return lam


def laplacian_extremes(laplacian) -> tuple[float, float, np.ndarray | None]:
    """(lambda_2, lambda_N, all eigenvalues or None) of a connected undirected Laplacian.

    Dense or small graphs are diagonalised exactly (:func:`laplacian_eigenvalues`).
    A sparse Laplacian with more than ``DENSE_EIGEN_LIMIT`` agents is not: lambda_N
    comes from Lanczos (``eigsh``) and lambda_2 from LOBPCG with the constant
    vector (the kernel) deflated, both to 1e-9 relative; the full spectrum is
    then None and callers verify on [lambda_2, lambda_N] instead.
    """
    import scipy.sparse as sp
    if not sp.issparse(laplacian) or laplacian.shape[0] <= DENSE_EIGEN_LIMIT:
        lam = laplacian_eigenvalues(laplacian)
        return float(lam[1]), float(lam[-1]), lam
    import scipy.sparse.csgraph as csgraph
    import scipy.sparse.linalg as spla

    L = sp.csr_matrix(laplacian, dtype=np.float64)
    N = L.shape[0]
    if L.shape[0] != L.shape[1]:
        raise ConfigError("laplacian", f"expected a square matrix, got shape {L.shape}")
    scale = max(1.0, float(abs(L).max()))
    if abs(L - L.T).max() > 1e-12 * scale:
        raise ConfigError("laplacian", "must be symmetric: the paper's graph is undirected")
    if np.abs(np.asarray(L.sum(axis=1)).ravel()).max() > 1e-9 * scale:
        raise ConfigError("laplacian", "row sums must be zero (L = D - A_G)")
    if csgraph.connected_components(L, directed=False)[0] != 1:
        raise ConfigError("laplacian", "the graph is disconnected (lambda_2 = 0); the paper needs a connected graph")
    lN = float(spla.eigsh(L, k=1, which="LA", tol=1e-12, return_eigenvectors=False)[0])
    if not math.isfinite(lN):
        _refuse_unresolvable_spectrum(L, 0.0, lN, scale)
    X = np.random.default_rng(0).standard_normal((N, 1))
    Y = np.ones((N, 1)) / math.sqrt(N)
    with warnings.catch_warnings():
        # LOBPCG warns when it stops at maxiter; convergence is checked below instead.
        warnings.simplefilter("ignore")
        vals, vecs = spla.lobpcg(L, X, Y=Y, largest=False, tol=1e-9, maxiter=5000)
    l2 = float(vals[0])
    v = vecs[:, 0]
    residual = float(np.linalg.norm(L @ v - l2 * v) / max(np.linalg.norm(v), 1e-300))
    if not (l2 > 0 and residual <= 1e-6 * lN):
        raise DesignError("eigenvalues", f"lambda_2 did not converge (residual {residual:.3g})")
    return l2, lN, None
