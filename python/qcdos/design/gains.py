"""Gains the paper assumes exist: the consensus gain K and the observer gain F.

:func:`consensus_gain` gives K with rho(J) < 1 (You & Xie's modified Riccati
design); :func:`observer_gain` gives F with rho(A - FC) below a target (pole
placement on the dual pair).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from ..errors import ConfigError, DesignError
from .graph import laplacian_extremes
from .linalg import as_matrix, pbh_failures, spectral_radius, unique_sorted

__all__ = ["consensus_gain", "observer_gain"]


def consensus_gain(A, B, laplacian, *, Q=None, max_iter: int = 100_000, tol: float = 1e-12) -> np.ndarray:
    """A consensus gain K with rho(J) < 1, J = diag(A - lambda_i B K, i = 2..N).

    You and Xie (IEEE TAC 56(10), 2011, "Network topology and communication
    data rate for consensus of discrete-time multi-agent systems"): with
    zeta = (lambda_N - lambda_2)/(lambda_N + lambda_2) let P > 0 solve the
    modified algebraic Riccati equation

        P = A^T P A - (1 - zeta^2) A^T P B (B^T P B)^{-1} B^T P A + Q,

    then ``K = 2/(lambda_2 + lambda_N) (B^T P B)^{-1} B^T P A`` makes every
    A - lambda_i B K Schur stable. P is found by fixed-point iteration from
    P = Q, which converges exactly when the MARE has a solution. For a single
    input the MARE is solvable iff (A, B) is stabilizable and
    ``prod_u |lambda_u(A)| < (1 + lambda_2/lambda_N) / (1 - lambda_2/lambda_N)``
    (= 1/zeta), the paper's consensusability condition. The result is always
    verified by computing rho(J).

    For the paper's scalar example (A = 1.1, B = 1, star graph) this gives
    K = 0.44 and rho(J) = 0.66, as printed in Section IV.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, w)
    laplacian : array_like or sparse, shape (N, N)
        Undirected, connected graph Laplacian.
    Q : array_like, shape (n, n), optional
        Positive definite weight (default identity).

    Returns
    -------
    K : ndarray, shape (w, n)

    Raises
    ------
    DesignError
        ``"stabilizability"`` if (A, B) is not stabilizable; ``"consensusability"``
        if the product condition fails (single input: no K exists) or the MARE
        iteration does not converge / does not give rho(J) < 1.
    ConfigError
        On malformed inputs (shapes, directed or disconnected graph).
    """
    A = as_matrix("A", A)
    B = as_matrix("B", B)
    n = A.shape[0]
    if A.shape != (n, n):
        raise ConfigError("A", f"expected a square matrix, got shape {A.shape}")
    if B.shape[0] != n:
        raise ConfigError("B", f"expected shape ({n}, w), got {B.shape}")
    l2, lN, lam = laplacian_extremes(laplacian)
    bad = pbh_failures(A, B, "right", only_unstable=True)
    if bad:
        raise DesignError("stabilizability", f"(A, B) is not stabilizable: uncontrollable eigenvalue(s) "
                          f"{', '.join(f'{x:.6g}' for x in bad)} with |lambda| >= 1")
    eig = np.linalg.eigvals(A)
    prod_u = float(np.prod([abs(x) for x in eig if abs(x) >= 1])) if np.any(np.abs(eig) >= 1) else 1.0
    zeta = (lN - l2) / (lN + l2)
    bound = math.inf if zeta == 0 else 1.0 / zeta
    cond_msg = (f"prod |lambda_u(A)| = {prod_u:.6g} must be < (1 + lambda_2/lambda_N)/(1 - lambda_2/lambda_N) = "
                f"{bound:.6g} (lambda_2 = {l2:.6g}, lambda_N = {lN:.6g})")
    if B.shape[1] == 1 and not prod_u < bound:
        raise DesignError("consensusability", "no consensus gain exists for this single-input agent and graph: "
                          + cond_msg)
    Qm = np.eye(n) if Q is None else as_matrix("Q", Q)
    P = Qm.copy()
    g = 1.0 - zeta ** 2
    converged = False
    why = f"did not converge within max_iter = {max_iter} iterations (raise max_iter: near the consensusability " \
          "limit the iteration is slow)"
    for _ in range(max_iter):
        BPB = B.T @ P @ B
        try:
            G = np.linalg.solve(BPB, B.T @ P @ A)
        except np.linalg.LinAlgError:
            why = ("stopped: B^T P B is singular because B has dependent columns (design with independent "
                   "inputs)" if np.linalg.matrix_rank(B) < B.shape[1] else
                   "diverged (B^T P B became singular), so no gain was found (the MARE has no solution)")
            break
        Pn = A.T @ P @ A - g * (A.T @ P @ B) @ G + Qm
        Pn = (Pn + Pn.T) / 2
        if not np.all(np.isfinite(Pn)) or np.abs(Pn).max() > 1e150:
            why = "diverged, so no gain was found (the MARE has no solution)"
            break
        if np.abs(Pn - P).max() <= tol * max(1.0, np.abs(Pn).max()):
            P = Pn
            converged = True
            break
        P = Pn
    if not converged:
        raise DesignError("consensusability", "the modified Riccati iteration " + why + "; " + cond_msg)
    K = (2.0 / (l2 + lN)) * np.linalg.solve(B.T @ P @ B, B.T @ P @ A)
    # Verify on the spectrum, or (large sparse graphs) on a fine grid of
    # [lambda_2, lambda_N] that contains it.
    check = lam[1:] if lam is not None else np.linspace(l2, lN, 513)
    rJ = max(spectral_radius(A - li * B @ K) for li in unique_sorted(np.asarray(check)))
    if not rJ < 1:
        raise DesignError("consensusability", f"the Riccati gain gives rho(J) = {rJ:.6g} >= 1; " + cond_msg)
    return K


def observer_gain(A, C, target: float, poles=None) -> np.ndarray:
    """Observer gain F with rho(A - F C) <= target by pole placement on the dual (A^T, C^T).

    Parameters
    ----------
    A : array_like, shape (n, n)
    C : array_like, shape (v, n)
    target : float
        Desired bound on rho(A - FC), 0 < target < 1 (the paper picks
        rho(A - FC) <= rho(J)).
    poles : array_like, optional
        Explicit observer poles (moduli <= target). By default n distinct real
        poles ``target * (1 - j/(2n))``, j = 0..n-1: distinct because
        ``place_poles`` cannot give a single-output system a repeated pole.

    Returns
    -------
    F : ndarray, shape (n, v)

    Raises
    ------
    DesignError
        ``"observability"`` if (A, C) is not observable (then some eigenvalue of
        A - FC is fixed for every F), ``"observer_gain"`` if placement fails.
        Outputs that depend on each other (rows of C) are fine: the placement
        uses C's row space.
    """
    A = as_matrix("A", A)
    C = as_matrix("C", C)
    n = A.shape[0]
    if A.shape != (n, n):
        raise ConfigError("A", f"expected a square matrix, got shape {A.shape}")
    if C.shape[1] != n:
        raise ConfigError("C", f"expected shape (v, {n}), got {C.shape}")
    if isinstance(target, bool) or not isinstance(target, numbers.Real) or not 0 < float(target) < 1:
        raise ConfigError("target", f"expected 0 < target < 1, got {target!r}")
    target = float(target)
    bad = pbh_failures(A, C, "below", only_unstable=False)
    if bad:
        raise DesignError("observability", f"(A, C) is not observable: unobservable eigenvalue(s) "
                          f"{', '.join(f'{x:.6g}' for x in bad)}; the paper assumes (A, C) observable")
    if poles is None:
        poles = target * (1.0 - np.arange(n) / (2.0 * n))
    poles = np.asarray(poles)
    if poles.shape != (n,):
        raise ConfigError("poles", f"expected {n} poles, got shape {poles.shape}")
    if np.any(np.abs(poles) > target * (1 + 1e-12)):
        raise ConfigError("poles", f"all poles must have modulus <= target = {target:g}")
    # place_poles needs independent outputs: with dependent rows of C, place on
    # an orthonormal basis of its row space, C_r = U_r^T C, and map back,
    # F = F_r U_r^T (then F C = F_r C_r). Independent rows are used as given.
    U, sv, _ = np.linalg.svd(C, full_matrices=False)
    rank = int(np.sum(sv > sv[0] * max(C.shape) * np.finfo(float).eps)) if sv.size and sv[0] > 0 else 0
    Ur = U[:, :rank] if rank < C.shape[0] else None
    import scipy.signal  # here, not at module import: it is slow to import and only this function needs it

    try:
        res = scipy.signal.place_poles(A.T, (C if Ur is None else Ur.T @ C).T, poles)
    except ValueError as exc:
        raise DesignError("observer_gain", f"pole placement failed: {exc}") from exc
    F = np.real(res.gain_matrix.T)
    if Ur is not None:
        F = F @ Ur.T
    r = spectral_radius(A - F @ C)
    if r > target * (1 + 1e-6):
        raise DesignError("observer_gain", f"placement gave rho(A - FC) = {r:.6g} > target {target:g} "
                          "(ill-conditioned placement)")
    return F
