"""Design calculator: the constants, bounds and checks of the paper's Sections III-IV.

Given a :class:`~qcdos.scenario.Scenario` (and optionally the DoS it must
survive), :func:`analyze` computes every quantity the paper's Lemma 3,
Theorem 1 and Proposition 2 use, says which of the paper's conditions hold,
and names every assumption the scenario breaks. Helpers design the gains the
paper assumes exist (:func:`consensus_gain`, :func:`observer_gain`) and the
scalar-agent quantities of Proposition 2 (:func:`scalar_gamma2`,
:func:`scalar_dos_bound`).

Norms
-----
``||.||`` is the induced 2-norm (spectral norm) and ``||.||_inf`` the induced
infinity-norm (maximum absolute row sum), as in the paper's notation section.
The 2-norm is the one that reproduces the printed C_A = 1.0607 and
C_J = 1.1070 of Section IV (the infinity-norm gives 1.2071 and 1.2909); see
``docs/theory.md``.

Transient constants
-------------------
The paper's C_A, C_J, C_2, C_4 are the smallest C with
``||(M/g)^k|| <= C (rho(M)/g)^k`` for all k >= 0. The factor g cancels, so

    C(M) = sup_{k >= 0} ||M^k|| / rho(M)^k,

computed by :func:`transient_constant` with a certified stopping rule (see its
docstring). When a peripheral eigenvalue (modulus rho(M)) is defective the
ratio grows without bound and the constant is reported as ``inf`` with the
reason; it is never silently replaced by a number.

JSON
----
:meth:`DesignReport.to_dict` / :meth:`DesignReport.to_json` write ``inf`` as the
string ``"inf"`` (and ``-inf``/``nan`` as ``"-inf"``/``"nan"``), because JSON has
no infinity; quantities that were not computed (no DoS given, no ``C_x0``
given, not applicable) are ``null``. :meth:`DesignReport.from_dict` inverts it.
"""

from __future__ import annotations

import json
import math
import warnings
import numbers
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

import numpy as np
import scipy.linalg as sla
import scipy.signal
import scipy.sparse as sp

from .scenario import _matrix
from .errors import ConfigError, DesignError

__all__ = [
    "DosConstants",
    "TransientConstant",
    "DesignReport",
    "analyze",
    "transient_constant",
    "spectral_radius",
    "consensus_gain",
    "observer_gain",
    "scalar_gamma2",
    "scalar_dos_bound",
    "max_consecutive_losses",
    "laplacian_eigenvalues",
]


# --------------------------------------------------------------------------- small helpers


def spectral_radius(M) -> float:
    """rho(M), the largest eigenvalue modulus (0 for an empty matrix)."""
    M = np.atleast_2d(np.asarray(M, dtype=np.float64))
    if M.size == 0:
        return 0.0
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def _norm2(M) -> float:
    M = np.atleast_2d(np.asarray(M))
    return float(np.linalg.norm(M, 2)) if M.size else 0.0


def _norm_inf(M) -> float:
    if sp.issparse(M):
        return float(abs(M).sum(axis=1).max()) if M.shape[0] else 0.0
    M = np.atleast_2d(np.asarray(M))
    return float(np.abs(M).sum(axis=1).max()) if M.size else 0.0


def _as_matrix(name: str, value) -> np.ndarray:
    """Finite float64 2-D matrix of any shape (the Scenario's converter)."""
    return _matrix(name, value, (None, None))


def laplacian_eigenvalues(laplacian) -> np.ndarray:
    """Sorted eigenvalues 0 = lambda_1 <= lambda_2 <= ... <= lambda_N of a symmetric Laplacian.

    Raises
    ------
    ConfigError
        If the matrix is not square/symmetric (the paper's graph is undirected),
        or the graph is disconnected (lambda_2 = 0).
    """
    L = laplacian.toarray() if sp.issparse(laplacian) else _as_matrix("laplacian", laplacian)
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
    if lam[1] <= 1e-10 * scale:
        raise ConfigError("laplacian", "the graph is disconnected (lambda_2 = 0); the paper needs a connected graph")
    return lam


#: Above this many agents a sparse Laplacian is not diagonalised densely: the
#: gain design needs only lambda_2 and lambda_N (You & Xie's gain stabilises
#: A - lambda B K for every lambda in [lambda_2, lambda_N]).
DENSE_EIGEN_LIMIT = 2000


def laplacian_extremes(laplacian) -> tuple[float, float, np.ndarray | None]:
    """(lambda_2, lambda_N, all eigenvalues or None) of a connected undirected Laplacian.

    Dense or small graphs are diagonalised exactly (:func:`laplacian_eigenvalues`).
    A sparse Laplacian with more than ``DENSE_EIGEN_LIMIT`` agents is not: lambda_N
    comes from Lanczos (``eigsh``) and lambda_2 from LOBPCG with the constant
    vector (the kernel) deflated, both to 1e-9 relative; the full spectrum is
    then None and callers verify on [lambda_2, lambda_N] instead.
    """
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


def _unique_sorted(values: np.ndarray, rtol: float = 1e-10) -> np.ndarray:
    """Distinct values (within rtol of the largest); J_i repeats for repeated lambda_i."""
    out: list[float] = []
    scale = max(1.0, float(np.max(np.abs(values)))) if values.size else 1.0
    for v in np.sort(values):
        if not out or abs(v - out[-1]) > rtol * scale:
            out.append(float(v))
    return np.array(out)


# --------------------------------------------------------------------------- transient constants


@dataclass(frozen=True)
class TransientConstant:
    """C(M) = sup_k ||M^k|| / rho(M)^k with the certificate of how it was obtained.

    Attributes
    ----------
    value : float
        The constant reported to the design (``upper``; ``inf`` when none exists).
    lower, upper : float
        Certified enclosure ``lower <= C(M) <= upper`` (up to rounding).
    exact : bool
        ``upper - lower <= rtol * lower`` was reached.
    finite : bool
        False when no finite constant exists.
    reason : str
        Why the constant is infinite or not exact ("" otherwise).
    iterations : int
        Powers of M evaluated.
    k_max : int
        A power at which the largest observed ratio was attained.
    rho : float
        rho(M).
    """

    value: float
    lower: float
    upper: float
    exact: bool
    finite: bool
    reason: str
    iterations: int
    k_max: int
    rho: float

    def to_dict(self) -> dict:
        return {f.name: _json_value(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls, d: Mapping) -> "TransientConstant":
        kw = {f.name: _from_json_value(d[f.name]) for f in fields(cls)}
        return cls(**kw)


def _infinite(reason: str, rho: float) -> TransientConstant:
    return TransientConstant(math.inf, math.inf, math.inf, True, False, reason, 0, 0, rho)


def transient_constant(M, *, rtol: float = 1e-12, peripheral_tol: float = 1e-9,
                       rank_tol: float = 1e-7, defect_tol: float = 1e-5, max_iter: int = 200_000,
                       max_period: int = 1000) -> TransientConstant:
    """Smallest C with ``||M^k|| <= C rho(M)^k`` for all k >= 0 (2-norm).

    This is the paper's C_A, C_J, C_2, C_4: ``||(M/g)^k|| <= C (rho(M)/g)^k``
    for any g > 0 is the same inequality, so C does not depend on gamma.

    Method and stopping rule
    ------------------------
    Let ``Mn = M / rho(M)``. A complex Schur form, reordered so the
    *peripheral* eigenvalues (modulus within ``peripheral_tol`` of 1) come
    first, gives the spectral projector E onto their invariant subspace
    (one Sylvester solve). Then ``Mn^k = P(k) + N^k`` with ``P(k) = Mn^k E`` and
    ``N = Mn (I - E)``, ``rho(N) < 1``.

    1. *Defective peripheral eigenvalue*: eigenvalues of Mn with modulus
       >= 1 - ``defect_tol`` are clustered (radius ``defect_tol``; a computed
       Jordan block of size s splits by ~eps^(1/s)); if a cluster's size (the
       algebraic multiplicity) exceeds its geometric multiplicity (nullity of
       ``Mn - mu I`` decided with ``rank_tol``), ``||Mn^k||`` grows like a power
       of k and no finite constant exists -> ``inf`` with the reason. A
       non-defective matrix whose eigenvalues are closer than ``defect_tol``
       to forming a Jordan block on the circle is also reported ``inf``
       (its constant is >~ 1/defect_tol and not resolvable in double).
    2. Otherwise P is bounded. If all peripheral eigenvalues are q-th roots of
       unity (q <= ``max_period``; always q = 1 when rho(M) itself is the only
       one, as in the paper's examples) P(k) is q-periodic and
       ``Pmax = max_{1<=j<=q} ||P(j)||`` is its exact sup; otherwise an upper
       bound ``cond(V) ||[I, -Y]||`` from the eigenvectors V of the peripheral
       block is used and the result may be only an enclosure.
    3. Iterate k = 1, 2, ...: ``lower = max(1, max_{j<=k} ||Mn^j||, Pmax)``
       (Pmax is the limsup, so it is a lower bound in the periodic case).
       Let p be the first power with ``beta = ||N^p|| <= 1/2``. For any k' > k,
       writing k' = j + i p with k-p < j <= k and i >= 1,
       ``||N^k'|| <= beta max_{k-p<j<=k} ||N^j||`` (submultiplicativity), hence
       ``sup_{k'>k} ||Mn^k'|| <= Pmax + beta max_{k-p<j<=k} ||N^j||`` and
       ``upper = max(max_{j<=k} ||Mn^j||, that)``. Stop when
       ``upper - lower <= rtol * lower``. Since ``||N^k|| -> 0`` geometrically
       this terminates; the enclosure is rigorous up to rounding in the
       products (relative error ~ k eps cond).
    4. If ``max_iter`` is reached first, the tail is bounded with the
       Lyapunov certificate X = sum_k (N^H)^k N^k:
       ``||N^k|| <= sqrt(lambda_max(X)) (1 - 1/lambda_max(X))^{k/2}``, and the
       result is flagged ``exact=False``.

    Parameters
    ----------
    M : array_like, shape (m, m)
    rtol : float
        Relative width of the certified enclosure at which to stop.
    peripheral_tol : float
        Eigenvalues with ``|mu| >= (1 - peripheral_tol) rho`` count as peripheral
        (computed eigenvalues are only that accurate).
    rank_tol : float
        Relative singular-value threshold of the geometric-multiplicity test.
    defect_tol : float
        Distance to the circle and cluster radius of the Jordan-structure test.
    max_iter : int
        Cap on powers evaluated.
    max_period : int
        Largest period q tried for roots of unity on the spectral circle.

    Returns
    -------
    TransientConstant
    """
    M = _as_matrix("M", M)
    if M.shape[0] != M.shape[1]:
        raise ConfigError("M", f"expected a square matrix, got shape {M.shape}")
    m = M.shape[0]
    rho = spectral_radius(M)
    normM = _norm2(M)
    if rho <= 1e-14 * max(1.0, normM):
        if normM == 0.0:
            # ||M^0|| = 1 and M^k = 0 afterwards: C = 1 with the convention 0^0 = 1.
            return TransientConstant(1.0, 1.0, 1.0, True, True, "", 0, 0, 0.0)
        return _infinite("rho(M) = 0 but M != 0 (nilpotent): ||M|| <= C rho(M) = 0 fails at k = 1", 0.0)
    Mn = M / rho
    thr = 1.0 - peripheral_tol
    T, Z, p = sla.schur(Mn.astype(np.complex128), output="complex", sort=lambda x: abs(x) >= thr)
    mu = np.diag(T)[:p]

    # 1. Jordan structure near the spectral circle. A computed Jordan block of size s splits
    # into eigenvalues ~eps^(1/s) apart, some of them inside the circle, so clusters are
    # formed among all eigenvalues within ``defect_tol`` of it, not just the peripheral ones.
    ev = np.linalg.eigvals(Mn)
    near = [complex(x) for x in ev if abs(x) >= 1.0 - defect_tol]
    clusters: list[list[complex]] = []
    for x in near:
        for c in clusters:
            if abs(x - c[0]) < defect_tol:
                c.append(x)
                break
        else:
            clusters.append([x])
    for c in clusters:
        if len(c) < 2:
            continue
        centre = complex(np.mean(c))
        sv = np.linalg.svd(Mn - centre * np.eye(m), compute_uv=False)
        # Distinct eigenvalues of a diagonalisable cluster leave singular values
        # of the size of their distance to the centre; a Jordan block leaves one
        # of the size of its coupling. So the threshold grows with the cluster's
        # spread (a diagonal matrix with eigenvalues 1e-6 apart is not defective).
        spread = max(abs(x - centre) for x in c)
        geometric = int(np.sum(sv <= max(rank_tol, 10.0 * spread) * max(1.0, sv[0])))
        if geometric < len(c):
            return _infinite(
                f"defective eigenvalue {centre * rho:.6g} on the spectral circle (algebraic multiplicity "
                f"{len(c)}, geometric {geometric}, eigenvalues within {defect_tol:g} relative counted as one): "
                f"||M^k||/rho^k grows like k^{len(c) - geometric}, no finite constant exists", rho)

    # Spectral projector onto the peripheral invariant subspace (Schur coordinates).
    if p == m:
        Y = np.zeros((p, 0), dtype=np.complex128)
    else:
        with warnings.catch_warnings():
            # Ill-conditioning (eigenvalues near the peripheral cut) shows up as a slow
            # enclosure, not as a silent error: the stopping rule checks the result.
            warnings.simplefilter("ignore", sla.LinAlgWarning)
            Y = sla.solve_sylvester(T[:p, :p], -T[p:, p:], -T[:p, p:])
    ET = np.zeros((m, m), dtype=np.complex128)
    ET[:p, :p] = np.eye(p)
    ET[:p, p:] = -Y
    E = (Z @ ET @ Z.conj().T)
    if np.isrealobj(M):
        E = E.real  # the peripheral set is closed under conjugation, so E is real
    PE = Mn @ E
    Nmat = Mn - PE

    # 2. The bounded peripheral part P(k) = Mn^k E.
    period = 0
    if p:
        ang = np.angle(mu) / (2 * np.pi)
        for q in range(1, max_period + 1):
            if np.all(np.abs(q * ang - np.round(q * ang)) < 1e-9):
                period = q
                break
    notes = ""
    if p == 0:
        Pmax, Pexact = 0.0, True
    elif period:
        Pk = E.copy()
        Pmax = 0.0
        for _ in range(period):
            Pk = Mn @ Pk
            Pmax = max(Pmax, _norm2(Pk))
        Pexact = True
    else:
        Pmax, Pexact, notes = _quasi_periodic_sup(T[:p, :p], Z[:, :p], ET[:p, :] @ Z.conj().T, mu)

    # 3. Iterate with the certified tail bound.
    if isinstance(Pexact, float):
        # quasi-periodic single-frequency case: Pexact is a certified lower bound of the limsup
        lower = max(1.0, Pexact)
        Pexact = False
    else:
        lower = max(1.0, Pmax) if Pexact else 1.0
    observed = 1.0
    k_max = 0
    Mk = np.eye(m)
    Nk = np.eye(m)
    nhist: list[float] = []
    pstep = 0
    beta = 1.0
    upper = math.inf
    k = 0
    while k < max_iter:
        k += 1
        Mk = Mk @ Mn
        Nk = Nk @ Nmat
        mk = _norm2(Mk)
        nk = _norm2(Nk)
        nhist.append(nk)
        if mk > observed:
            observed, k_max = mk, k
        lower = max(lower, observed)
        if nk == 0.0:
            # N is nilpotent: from here on Mn^k = P(k) exactly.
            upper = max(observed, Pmax)
            break
        if not pstep and nk <= 0.5:
            pstep, beta = k, nk
        if pstep and k >= pstep:
            window = max(nhist[k - pstep:k])
            upper = max(observed, Pmax + beta * window)
            # Stop when the enclosure has closed, or when the tail can no longer move it
            # (the remaining gap is then the quasi-periodic limsup enclosure, if any).
            if upper - lower <= rtol * lower or beta * window <= rtol * lower:
                break
    else:
        # 4. max_iter reached. With p found, ``upper`` already holds the certified window
        # bound; without it, bound the tail by the Lyapunov certificate X = sum (N^H)^k N^k.
        if not pstep:
            X = sla.solve_discrete_lyapunov(Nmat.conj().T, np.eye(m))
            lmax = float(np.max(np.linalg.eigvalsh((X + X.conj().T) / 2)))
            tail = math.sqrt(lmax) * (1.0 - 1.0 / lmax) ** (k / 2) if lmax > 1 else 0.0
            upper = max(observed, Pmax + tail)
        notes = (notes + "; " if notes else "") + f"max_iter={max_iter} reached before the enclosure closed"
    exact = bool(upper - lower <= rtol * lower)
    if not exact and not notes:
        notes = "enclosure did not close to rtol"
    return TransientConstant(float(upper), float(lower), float(upper), exact, True, "" if exact else notes,
                             k, k_max, rho)


def _quasi_periodic_sup(T11, Z1, Wrows, mu, grid: int = 1 << 16):
    """sup_k ||P(k)|| for peripheral eigenvalues that are not all roots of unity.

    P(k) = Z1 T11^k Wrows. With T11 = V D V^{-1} (semisimple), P(k) is a sum of
    unimodular phases times fixed matrices. When the phases are generated by a
    single irrational angle phi (one conjugate pair mu, conj(mu), plus real
    eigenvalues +-1), the orbit (k mod 2, k phi mod 2 pi) is dense in
    {0, 1} x circle, so sup_k ||P(k)|| = max over parity s and theta of
    ||E_+ + (-1)^s E_- + 2 Re(e^{i theta} E_mu)||. That function of theta is
    Lipschitz with constant 2 ||E_mu||, so the best of a G-point grid is a
    value the orbit approaches (a lower bound of the limsup) and adding
    2 ||E_mu|| pi / G gives an upper bound.
    Otherwise fall back to ||P(k)|| <= cond(V) ||Z1|| ||Wrows|| (no lower bound).

    Returns
    -------
    (upper, lower, note) : (float, float or False, str)
        ``lower`` is False when only the cond(V) upper bound is available.
    """
    d, V = np.linalg.eig(T11)
    W = np.linalg.inv(V)
    L = Z1 @ V
    R = W @ Wrows
    real_pos = np.abs(d - 1) < 1e-6
    real_neg = np.abs(d + 1) < 1e-6
    rest = ~(real_pos | real_neg)
    if np.any(rest):
        ref = d[rest][0]
        upper_half = rest & (np.abs(d - ref) < 1e-5)
        lower_half = rest & (np.abs(d - np.conj(ref)) < 1e-5)
        single = abs(ref.imag) > 1e-9 and np.all(upper_half | lower_half | real_pos | real_neg)
    else:
        single = False
    if not single:
        bound = float(np.linalg.cond(V)) * _norm2(Z1) * _norm2(Wrows)
        return bound, False, ("peripheral eigenvalues rotate with several incommensurate angles: the limsup is "
                              "bounded by cond(V)||Z1|| ||W||, so the result is an enclosure")
    part = lambda mask: (L[:, mask] @ R[mask, :])  # noqa: E731
    Ep, En, Emu = part(real_pos), part(real_neg), part(upper_half)
    th = np.linspace(0.0, 2 * np.pi, grid, endpoint=False)
    best = 0.0
    m = Emu.shape[0]
    chunk = max(1, (1 << 21) // max(1, m * m))  # grid points per batch of SVDs: about 16 MB of matrices
    for sgn in ((1.0,) if not np.any(real_neg) else (1.0, -1.0)):
        base = Ep + sgn * En
        for lo in range(0, grid, chunk):
            phase = np.exp(1j * th[lo:lo + chunk])
            stack = base[None, :, :] + 2 * np.real(phase[:, None, None] * Emu[None, :, :])
            vals = np.linalg.svd(stack, compute_uv=False)[:, 0]
            best = max(best, float(vals.max()))
    slack = 2 * _norm2(Emu) * np.pi / grid
    return best + slack, best, (f"peripheral eigenvalues rotate by an irrational angle: limsup enclosed to "
                                f"{slack:.2e} by a {grid}-point grid (Lipschitz bound)")


#: Above this total size (N·n) C_J is computed block by block.
_BLOCKWISE_FROM = 64


def _block_transient_constant(blocks: list[np.ndarray], **kw) -> TransientConstant:
    """C of blockdiag(blocks), block by block.

    For a block-diagonal M, ||M^k|| = max_b ||B_b^k|| (2-norm), so
    C(M) = max_b sup_k ||B_b^k|| / rho^k with rho = rho(M) = max_b rho(B_b).
    Each term is the constant of blockdiag(B_b, [rho]): its spectral radius is
    rho, and the 1x1 block only adds 1 <= C (the k = 0 term). Identical blocks
    (a repeated Laplacian eigenvalue) are evaluated once. Used above
    ``_BLOCKWISE_FROM`` rows: the one large matrix costs O((Nn)^3) per power
    and, for peripheral eigenvalues that rotate by an irrational angle, a grid
    of 65536 (Nn)^2 matrices (out of memory at N = 200 agents, n = 2). The
    result is still a certified upper bound, but a block whose peripheral
    eigenvalues rotate adds its own grid slack (about 1e-4 relative), which the
    whole matrix may avoid.
    """
    if sum(np.shape(b)[0] for b in blocks) <= _BLOCKWISE_FROM:
        # Small networks: the whole matrix at once, which can close enclosures
        # that the blocks alone leave open (grid slack of rotating blocks).
        return transient_constant(sla.block_diag(*blocks), **kw)
    rho = max(spectral_radius(b) for b in blocks)
    unique: dict[bytes, np.ndarray] = {}
    for b in blocks:
        b = np.asarray(b)
        unique.setdefault(b.tobytes(), b)
    parts = [transient_constant(sla.block_diag(b, np.array([[rho]])), **kw) for b in unique.values()]
    top = max(parts, key=lambda t: t.upper)
    reasons = sorted({t.reason for t in parts if t.reason})
    return TransientConstant(top.upper, max(t.lower for t in parts), top.upper, all(t.exact for t in parts),
                             all(t.finite for t in parts), "; ".join(reasons), sum(t.iterations for t in parts),
                             top.k_max, rho)


# --------------------------------------------------------------------------- DoS constants


@dataclass(frozen=True)
class DosConstants:
    """The constants of Assumptions 1 and 2 (and, optionally, the known M).

    Parameters
    ----------
    eta : float
        Chattering bound, >= 0.
    tau_D : float
        Average dwell time between off/on transitions, > 0 (``inf``: no DoS).
    kappa : float
        Duration regularisation, >= 0.
    T : float
        Duration fraction parameter, > 1 (``inf``: no DoS time).
    max_consecutive : int, optional
        Maximum number of consecutive jammed instants M, if known; otherwise
        :func:`max_consecutive_losses` derives a bound from the four constants.
    """

    eta: float
    tau_D: float
    kappa: float
    T: float
    max_consecutive: int | None = None

    def __post_init__(self):
        def real(name, v, lo, strict):
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or math.isnan(float(v)):
                raise ConfigError(name, f"expected a real number, got {v!r}")
            v = float(v)
            if (strict and not v > lo) or (not strict and not v >= lo):
                raise ConfigError(name, f"must be {'>' if strict else '>='} {lo:g}, got {v!r}")
            return v
        object.__setattr__(self, "eta", real("eta", self.eta, 0.0, False))
        object.__setattr__(self, "kappa", real("kappa", self.kappa, 0.0, False))
        object.__setattr__(self, "tau_D", real("tau_D", self.tau_D, 0.0, True))
        object.__setattr__(self, "T", real("T", self.T, 1.0, True))
        if not math.isfinite(self.eta) or not math.isfinite(self.kappa):
            raise ConfigError("eta" if not math.isfinite(self.eta) else "kappa", "must be finite")
        mc = self.max_consecutive
        if mc is not None:
            if isinstance(mc, bool) or not isinstance(mc, numbers.Integral) or mc < 0:
                raise ConfigError("max_consecutive", f"expected an integer >= 0, got {mc!r}")
            object.__setattr__(self, "max_consecutive", int(mc))


def _power(base: float, exponent: float) -> float:
    """``base ** exponent`` for base > 0, inf where the float range ends (Python's
    ``**`` raises OverflowError there, which is not the ValueError of bad input:
    a bound that large is simply infinite)."""
    try:
        return base ** exponent
    except OverflowError:
        return math.inf


def max_consecutive_losses(dos: DosConstants, delta_t: float) -> int | None:
    """Bound M on consecutive jammed instants implied by Assumptions 1 and 2.

    Derivation: let the instants t_1 = k Delta, ..., t_m = (k+m-1) Delta all be
    jammed and covered by j distinct DoS intervals. Each of the j - 1 later
    intervals starts (an off/on transition) in (t_1, t_m], so Assumption 1 on
    the window [t_1, t_m] gives ``j - 1 <= eta + (m-1) Delta / tau_D``. Of the
    m - 1 gaps [t_i, t_{i+1}], the m - j whose ends lie in the same interval are
    entirely DoS time, so Assumption 2 gives
    ``(m - j) Delta <= kappa + (m-1) Delta / T``. Adding the two,

        (m - 1) Delta (1 - 1/T - Delta/tau_D) <= kappa + eta Delta,

    i.e. ``m <= 1 + (kappa + eta Delta) / (Delta (1 - 1/T - Delta/tau_D))``
    (needs ``1/T + Delta/tau_D < 1``, Lemma 1's condition). With a single
    interval (j = 1) this is ``m <= 1 + kappa / (Delta (1 - 1/T))``, but a run
    of pulses (tau_q = 0 at every instant) has |Xi| = 0, so the frequency term
    cannot be dropped in general.

    Returns
    -------
    int or None
        ``dos.max_consecutive`` when it is given; None when
        ``1/T + Delta/tau_D >= 1`` (no bound: DoS may be on forever).
    """
    if isinstance(delta_t, bool) or not isinstance(delta_t, numbers.Real) or not 0 < float(delta_t) < math.inf:
        raise ConfigError("delta_t", f"expected a finite real > 0, got {delta_t!r}")
    delta_t = float(delta_t)
    if dos.max_consecutive is not None:
        return dos.max_consecutive
    slack = 1.0 - 1.0 / dos.T - delta_t / dos.tau_D
    if slack <= 0:
        return None
    if dos.eta == 0.0 and dos.kappa == 0.0:
        return 0 if math.isinf(dos.tau_D) and math.isinf(dos.T) else 1
    return int(math.floor(1.0 + (dos.kappa + dos.eta * delta_t) / (delta_t * slack) + 1e-12))


def _dos_from(dos, horizon, delta_t) -> tuple[DosConstants | None, dict]:
    """(constants, info) from a DosConstants, a DosSchedule (duck-typed) or None."""
    if dos is None:
        return None, {}
    if isinstance(dos, DosConstants):
        return dos, {}
    if hasattr(dos, "statistics") and hasattr(dos, "fit"):
        if horizon is None:
            horizon = getattr(dos, "horizon", None)  # set by the generators and from_steps
        if horizon is None:
            raise ConfigError("horizon", "this DosSchedule has no horizon of its own: pass the averaging "
                              "horizon in seconds (analyze(..., horizon=10.0))")
        st = dos.statistics(horizon, delta_t)
        fit = dos.fit(st.tau_D, st.T, horizon=horizon, delta_t=delta_t)
        info = {"n": int(st.n), "jammed_time": float(st.jammed_time), "horizon": float(horizon),
                "level": float(st.level), "M_observed": int(st.max_consecutive_jammed)}
        if not st.T > 1:
            raise DesignError("dos_duration", f"T = horizon/|Xi| = {st.T:.6g} <= 1: Assumption 2 needs T > 1 "
                              "(DoS on all the time)")
        return DosConstants(eta=fit.eta, tau_D=st.tau_D, kappa=fit.kappa, T=st.T), info
    raise ConfigError("dos", f"expected a DosSchedule, a DosConstants or None, got {type(dos).__name__}")


# --------------------------------------------------------------------------- scalar helpers


def scalar_gamma2(a: float, rho_J: float, gamma1: float) -> float:
    """Proposition 2's zooming-out factor: ln gamma2 = ln gamma1 ln|a| / ln rho(J) (eq. gamma 2 DoS).

    Raises
    ------
    DesignError
        Unless |a| > 1 (Prop. 2's standing assumption) and 0 < rho(J) < gamma1 < 1.
    """
    a = abs(float(a))
    if not a > 1:
        raise DesignError("scalar_unstable", f"Proposition 2 assumes |A| > 1, got |A| = {a:g}")
    if not 0 < rho_J < 1:
        raise DesignError("consensus_gain", f"needs 0 < rho(J) < 1, got {rho_J:g}")
    if not rho_J < gamma1 < 1:
        raise DesignError("gamma1", f"needs rho(J) = {rho_J:g} < gamma1 < 1, got {gamma1:g}")
    return math.exp(math.log(gamma1) * math.log(a) / math.log(rho_J))


def scalar_dos_bound(a: float, rho_J: float) -> float:
    """-ln rho(J) / (ln|a| - ln rho(J)): the unquantized DoS bound (eq. optimal) Prop. 2 recovers."""
    a = abs(float(a))
    if not 0 < rho_J < 1:
        raise DesignError("consensus_gain", f"needs 0 < rho(J) < 1, got {rho_J:g}")
    if not a > rho_J:
        raise DesignError("scalar_unstable", f"needs |A| > rho(J), got |A| = {a:g}")
    return -math.log(rho_J) / (math.log(a) - math.log(rho_J))


# --------------------------------------------------------------------------- gain design


def _pbh_rank_ok(A: np.ndarray, X: np.ndarray, side: str, only_unstable: bool) -> list[complex]:
    """Eigenvalues failing the PBH rank test ([A - lam I, X] or [A - lam I; X])."""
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
    A = _as_matrix("A", A)
    B = _as_matrix("B", B)
    n = A.shape[0]
    if A.shape != (n, n):
        raise ConfigError("A", f"expected a square matrix, got shape {A.shape}")
    if B.shape[0] != n:
        raise ConfigError("B", f"expected shape ({n}, w), got {B.shape}")
    l2, lN, lam = laplacian_extremes(laplacian)
    bad = _pbh_rank_ok(A, B, "right", only_unstable=True)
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
    Qm = np.eye(n) if Q is None else _as_matrix("Q", Q)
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
    rJ = max(spectral_radius(A - li * B @ K) for li in _unique_sorted(np.asarray(check)))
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
    A = _as_matrix("A", A)
    C = _as_matrix("C", C)
    n = A.shape[0]
    if A.shape != (n, n):
        raise ConfigError("A", f"expected a square matrix, got shape {A.shape}")
    if C.shape[1] != n:
        raise ConfigError("C", f"expected shape (v, {n}), got {C.shape}")
    if isinstance(target, bool) or not isinstance(target, numbers.Real) or not 0 < float(target) < 1:
        raise ConfigError("target", f"expected 0 < target < 1, got {target!r}")
    target = float(target)
    bad = _pbh_rank_ok(A, C, "below", only_unstable=False)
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


# --------------------------------------------------------------------------- the report

#: (field, label, equation reference) in table order.
_ROWS: list[tuple[str, str, str]] = [
    ("route", "result applied", "Thm 1 (general) / Prop 2 (scalar, state measured)"),
    ("N", "agents N", "Sec II"),
    ("n", "state size n", "eq. (system)"),
    ("lambda_2", "lambda_2 (algebraic connectivity)", "Sec II"),
    ("lambda_N", "lambda_N (largest Laplacian eig.)", "Sec II"),
    ("rho_A", "rho(A)", "Sec II"),
    ("rho_J", "rho(J), J = diag(A - lambda_i B K)", "def. of J (Sec III-A)"),
    ("rho_observer", "rho(A - F C)", "eq. (observer error)"),
    ("C_A", "C_A: ||(A/g2)^k|| <= C_A (rho(A)/g2)^k", "Lemma 3, after (bound Lemma 3)"),
    ("C_J", "C_J: ||(J/g1)^k|| <= C_J (rho(J)/g1)^k", "Lemma 3, after (bound Lemma 3)"),
    ("C_2", "C_2: observer-error constant", "below (51)"),
    ("C_4", "C_4: ||(S/g2)^(m-1)|| <= C_4", "Theorem 1, def. of S"),
    ("gamma1", "gamma1 (zoom-in)", "(eq h), (34)"),
    ("gamma2", "gamma2 (zoom-out)", "(eq h), (34)"),
    ("gamma0", "gamma0 = max{rho(J)/g1, rho(A)/g2}", "Lemma 3, (47)"),
    ("lemma3_bound", "-ln gamma0 / ln(C_A C_J)", "(bound Lemma 3)"),
    ("theorem1_bound", "-ln g1 / (ln g2 - ln g1)", "(DoS bound)"),
    ("gamma2_scalar", "gamma2 from ln g2 = ln g1 ln A / ln rho(J)", "(gamma 2 DoS)"),
    ("scalar_dos_bound", "-ln rho(J) / (ln A - ln rho(J))", "(optimal), (72)"),
    ("scalar_consensus_bound", "min of the two terms", "(67)"),
    ("eta", "eta (DoS chattering)", "Assumption 1"),
    ("tau_D", "tau_D (DoS dwell time)", "Assumption 1"),
    ("kappa", "kappa", "Assumption 2"),
    ("T", "T", "Assumption 2"),
    ("dos_n", "n(0, horizon)", "Sec IV"),
    ("dos_jammed_time", "|Xi(0, horizon)| [s]", "Sec IV"),
    ("delta_over_tau_D", "Delta / tau_D", "(bound Lemma 3)"),
    ("dos_level", "1/T + Delta/tau_D", "(DoS bound)"),
    ("gamma3", "gamma3 = (C_A C_J)^(Delta/tau_D) gamma0", "(47)"),
    ("C_1", "C_1 = (C_A C_J)^eta", "(47)"),
    ("M_bound", "M: max consecutive losses (bound)", "Prop 2 proof, max_consecutive_losses()"),
    ("M_observed", "M observed in the schedule", "DosSchedule"),
    ("C_x0", "C_x0: ||x_i(0)||_inf <= C_x0", "Sec II-A"),
    ("theta0", "theta0", "(eq h)"),
    ("sigma", "sigma", "(quantizer)"),
    ("norm_L", "||L||, L = L_G (x) BK", "Lemma 3"),
    ("norm_H", "||H||, H = A_N + L_G (x) BK", "(HK)"),
    ("norm_P", "||P||, P = L - F_N C_N", "(HK)"),
    ("norm_AFC_inf", "||[A  FC]||_inf", "Theorem 1 (zeta)"),
    ("C_3", "C_3", "Lemma 3, (upper bound)"),
    ("C_5", "C_5", "Theorem 1"),
    ("zeta", "zeta", "Theorem 1 / (65)"),
    ("C_6", "C_6", "(scalar 60)"),
    ("gamma4", "gamma4", "(scalar 60)"),
    ("C_7", "C_7", "Prop 2 proof"),
    ("norm_LH_inf", "||[L  H]||_inf", "Prop 2 (1)"),
    ("quantizer_rhs", "required (2R+1) sigma >=", "(Theorem quantizer) / Prop 2 (1)"),
    ("R_required", "smallest sufficient R", "from quantizer_rhs"),
    ("bits_required", "bits per component ceil(log2(2R+1))", "DESIGN.md"),
    ("R", "R of the scenario", "(quantizer)"),
]


@dataclass
class DesignReport:
    """Everything :func:`analyze` computed; ``None`` = not computed (see ``notes``).

    ``conditions`` maps a condition name to True/False (None when it could not
    be evaluated, e.g. DoS not given); ``violations`` lists
    ``(assumption, message)`` for every assumption of the paper the scenario
    breaks; ``constants`` holds the :class:`TransientConstant` certificates of
    C_A, C_J, C_2, C_4. Print it (``str(report)`` / :meth:`to_table`) for the
    table with equation references.
    """

    route: str = "theorem1"
    N: int | None = None
    n: int | None = None
    lambda_2: float | None = None
    lambda_N: float | None = None
    rho_A: float | None = None
    rho_J: float | None = None
    rho_observer: float | None = None
    C_A: float | None = None
    C_J: float | None = None
    C_2: float | None = None
    C_4: float | None = None
    gamma1: float | None = None
    gamma2: float | None = None
    gamma0: float | None = None
    lemma3_bound: float | None = None
    theorem1_bound: float | None = None
    gamma2_scalar: float | None = None
    scalar_dos_bound: float | None = None
    scalar_consensus_bound: float | None = None
    eta: float | None = None
    tau_D: float | None = None
    kappa: float | None = None
    T: float | None = None
    dos_n: int | None = None
    dos_jammed_time: float | None = None
    delta_over_tau_D: float | None = None
    dos_level: float | None = None
    gamma3: float | None = None
    C_1: float | None = None
    M_bound: int | None = None
    M_observed: int | None = None
    C_x0: float | None = None
    theta0: float | None = None
    sigma: float | None = None
    norm_L: float | None = None
    norm_H: float | None = None
    norm_P: float | None = None
    norm_AFC_inf: float | None = None
    C_3: float | None = None
    C_5: float | None = None
    zeta: float | None = None
    C_6: float | None = None
    gamma4: float | None = None
    C_7: float | None = None
    norm_LH_inf: float | None = None
    quantizer_rhs: float | None = None
    R_required: int | None = None
    bits_required: int | None = None
    R: int | None = None
    conditions: dict = field(default_factory=dict)
    violations: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    constants: dict = field(default_factory=dict)

    # -- convenience
    @property
    def ok(self) -> bool:
        """No violation and every evaluated condition holds."""
        return not self.violations and all(v is not False for v in self.conditions.values())

    def violated(self, assumption: str) -> bool:
        """True if ``assumption`` is among the violations."""
        return any(a == assumption for a, _ in self.violations)

    # -- table
    def to_table(self) -> str:
        """Readable table: quantity, value, the paper's equation; then conditions, violations, notes."""
        rows = []
        for name, label, eq in _ROWS:
            v = getattr(self, name)
            if v is None:
                continue
            rows.append((label, _fmt(v), eq))
        w0 = max(len(r[0]) for r in rows)
        w1 = max(len(r[1]) for r in rows)
        out = [f"{'quantity':<{w0}}  {'value':>{w1}}  equation", "-" * (w0 + w1 + 14)]
        out += [f"{a:<{w0}}  {b:>{w1}}  {c}" for a, b, c in rows]
        for name, c in self.constants.items():
            if not c.finite or not c.exact:
                out.append(f"  note {name}: {c.reason}")
        if self.conditions:
            out.append("")
            out.append("conditions:")
            for k, v in self.conditions.items():
                out.append(f"  {k:<34} {'n/a' if v is None else ('holds' if v else 'FAILS')}")
        out.append("")
        out.append("violations:" + ("" if self.violations else " none"))
        out += [f"  [{a}] {m}" for a, m in self.violations]
        if self.notes:
            out.append("notes:")
            out += [f"  - {m}" for m in self.notes]
        return "\n".join(out)

    def __str__(self) -> str:
        return self.to_table()

    # -- dict / JSON
    def to_dict(self) -> dict:
        """Plain dict; inf/nan as the strings "inf"/"-inf"/"nan", missing as None (JSON null)."""
        d: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "constants":
                d[f.name] = {k: c.to_dict() for k, c in v.items()}
            elif f.name == "violations":
                d[f.name] = [[a, m] for a, m in v]
            elif f.name == "conditions":
                d[f.name] = dict(v)
            elif f.name == "notes":
                d[f.name] = list(v)
            else:
                d[f.name] = _json_value(v)
        return d

    def to_json(self, **kw) -> str:
        """JSON text of :meth:`to_dict` (strictly valid JSON: no Infinity/NaN tokens)."""
        return json.dumps(self.to_dict(), allow_nan=False, **kw)

    @classmethod
    def from_dict(cls, d: Mapping) -> "DesignReport":
        """Inverse of :meth:`to_dict`."""
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise ConfigError("report", f"unknown keys {sorted(unknown)}")
        kw: dict[str, Any] = {}
        for k, v in d.items():
            if k == "constants":
                kw[k] = {name: TransientConstant.from_dict(c) for name, c in v.items()}
            elif k == "violations":
                kw[k] = [(a, m) for a, m in v]
            elif k in ("conditions", "notes"):
                kw[k] = type(getattr(cls(), k))(v)
            else:
                kw[k] = _from_json_value(v)
        return cls(**kw)

    @classmethod
    def from_json(cls, text: str) -> "DesignReport":
        return cls.from_dict(json.loads(text))


def _json_value(v):
    """JSON-safe copy: NumPy scalars/arrays to Python, non-finite floats to "inf"/"-inf"/"nan"."""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (numbers.Integral,)):
        return int(v)
    if isinstance(v, numbers.Real):
        v = float(v)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    if isinstance(v, dict):
        return {str(k): _json_value(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_value(x) for x in v]
    if isinstance(v, np.ndarray):
        return _json_value(v.tolist())
    return v


def _from_json_value(v):
    if v in ("inf", "-inf", "nan"):
        return float(v)
    return v


def _fmt(v) -> str:
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        v = float(v)
        if math.isinf(v):
            return "inf"
        if v != 0 and (abs(v) >= 1e6 or abs(v) < 1e-3):
            return f"{v:.6e}"
        return f"{v:.6g}"
    return str(v)


# --------------------------------------------------------------------------- analyze


def analyze(scenario, dos=None, C_x0: float | None = None, horizon: float | None = None) -> DesignReport:
    """Compute the paper's design quantities for ``scenario`` and check its assumptions.

    Parameters
    ----------
    scenario : Scenario
        Validated scenario (its constructor already refuses directed or
        disconnected graphs and gamma1 outside (0, 1) with ``ConfigError``).
    dos : DosSchedule or DosConstants, optional
        The DoS to check. A schedule (duck-typed: ``statistics(horizon,
        delta_t)`` and ``fit(tau_D, T, horizon=, delta_t=)``) is averaged over
        ``[0, horizon]`` as in Section IV and its smallest eta, kappa fitted;
        constants are used as given. Without it, DoS-dependent quantities
        (gamma3, C_1, C_3, C_5, C_6, C_7, M, the DoS conditions) are None.
    C_x0 : float, optional
        Bound ``||x_i(0)||_inf <= C_x0`` (Sec. II-A). Needed for the quantizer
        requirement; without it those quantities are None (a note gives
        ``max |x0|`` of the scenario as a candidate).
    horizon : float, optional
        Averaging horizon in seconds for a DosSchedule; default: the schedule's own
        ``horizon`` (set by the generators and ``from_steps``).

    Returns
    -------
    DesignReport

    Notes
    -----
    Scalar agents with the state measured (n = 1, ``F is None``) are routed
    to Proposition 2 (``report.route == "proposition2"``): its quantizer
    requirement, DoS condition (67) and gamma2 rule (gamma 2 DoS) decide the
    conditions; the general quantities are still reported. Other scenarios
    use Lemma 3 and Theorem 1. With ``F is None`` and n > 1 the observer
    error is identically zero: the C_2 terms vanish and C_4 reduces to C_A.
    """
    for attr in ("A", "B", "C", "K", "laplacian", "gamma1", "gamma2", "sigma", "theta0", "R", "delta_t"):
        if not hasattr(scenario, attr):
            raise ConfigError("scenario", f"expected a qcdos.Scenario, got {type(scenario).__name__}")
    A, B, Cm, K = scenario.A, scenario.B, scenario.C, scenario.K
    F = scenario.F
    n = A.shape[0]
    lam = laplacian_eigenvalues(scenario.laplacian)
    N = lam.size
    Lg = scenario.laplacian.toarray() if sp.issparse(scenario.laplacian) else np.asarray(scenario.laplacian)
    g1, g2 = float(scenario.gamma1), float(scenario.gamma2)
    dt = float(scenario.delta_t)
    sigma, theta0 = float(scenario.sigma), float(scenario.theta0)
    measured = F is None
    scalar = n == 1 and measured
    rep = DesignReport(route="proposition2" if scalar else "theorem1", N=N, n=n,
                       lambda_2=float(lam[1]), lambda_N=float(lam[-1]), gamma1=g1, gamma2=g2,
                       sigma=sigma, theta0=theta0, R=int(scenario.R))
    viol = rep.violations
    cond = rep.conditions
    notes = rep.notes

    # --- spectra and structural assumptions (Sec II, III-A)
    rho_A = spectral_radius(A)
    rep.rho_A = rho_A
    BK = B @ K
    lam_d = _unique_sorted(lam[1:])
    J_blocks = [A - li * BK for li in lam_d]
    rho_J = max(spectral_radius(Jb) for Jb in J_blocks)
    rep.rho_J = rho_J
    FC = np.zeros((n, n)) if measured else F @ Cm
    AFC = A - FC
    rep.rho_observer = None if measured else spectral_radius(AFC)

    if rho_A < 1:
        viol.append(("rho_A_ge_1", f"rho(A) = {rho_A:.6g} < 1: the paper assumes rho(A) >= 1; consensus is "
                     "trivial with u = 0 (the bounds below still evaluate, but are not needed)"))
    bad = _pbh_rank_ok(A, B, "right", only_unstable=True)
    if bad:
        viol.append(("stabilizability", f"(A, B) not stabilizable (eigenvalues {', '.join(f'{x:.4g}' for x in bad)})"))
    if not measured:
        bad = _pbh_rank_ok(A, Cm, "below", only_unstable=False)
        if bad:
            viol.append(("observability", "(A, C) not observable (eigenvalues "
                         f"{', '.join(f'{x:.4g}' for x in bad)}); the paper assumes (A, C) observable"))
    cond["rho_J < 1"] = rho_J < 1
    if not rho_J < 1:
        viol.append(("consensus_gain", f"rho(J) = {rho_J:.6g} >= 1: K does not achieve consensus even "
                     "without DoS (see consensus_gain())"))
    cond["rho(J) < gamma1 < 1"] = rho_J < g1 < 1
    if not rho_J < g1:
        viol.append(("gamma1", f"gamma1 = {g1:g} must exceed rho(J) = {rho_J:.6g} (34)"))
    if not measured:
        ro = rep.rho_observer
        cond["rho(A - FC) < gamma1"] = ro < g1
        if not ro < 1:
            viol.append(("observer", f"rho(A - FC) = {ro:.6g} >= 1: the observer does not converge"))
        elif not ro < g1:
            viol.append(("observer", f"rho(A - FC) = {ro:.6g} >= gamma1 = {g1:g}: (51) needs "
                         "rho(A - FC)/gamma1 < 1 (the paper picks rho(A - FC) <= rho(J))"))
        elif ro > rho_J:
            notes.append(f"rho(A - FC) = {ro:.6g} > rho(J): not the paper's rule rho(A - FC) <= rho(J), "
                         "but (51) only needs rho(A - FC) < gamma1, which holds")
    if scalar:
        cond["gamma2 > rho(A)"] = None  # not required by Proposition 2
        notes.append("scalar agent, state measured: Proposition 2 applies (no DoS frequency constraint, "
                     "gamma2 may be < |A|); Lemma 3 / Theorem 1 quantities are shown for reference only")
    else:
        cond["gamma2 > rho(A)"] = g2 > rho_A
        if not g2 > rho_A:
            viol.append(("gamma2", f"gamma2 = {g2:g} must exceed rho(A) = {rho_A:.6g} (34)"))

    # --- transient constants (2-norm)
    cA = transient_constant(A)
    cJ = _block_transient_constant(J_blocks)
    rep.constants["C_A"] = cA
    rep.constants["C_J"] = cJ
    rep.C_A, rep.C_J = cA.value, cJ.value
    if measured:
        cS = cA  # xi_o = 0: only the A_N block of S acts (Theorem 1 proof, c))
        notes.append("state measured (F = None): e_o = 0, so C_2 does not apply and C_4 = C_A")
    else:
        c2 = transient_constant(AFC)
        rep.constants["C_2"] = c2
        rep.C_2 = c2.value
        S1 = np.block([[A, FC], [np.zeros((n, n)), AFC]])
        cS = transient_constant(S1)  # S is permutation-similar to I_N (x) S1 (orthogonal: same 2-norms)
    rep.constants["C_4"] = cS
    rep.C_4 = cS.value
    for name, c in rep.constants.items():
        if not c.finite:
            viol.append(("finite_constant", f"{name}: {c.reason}"))

    # --- Lemma 3 / Theorem 1 DoS-free quantities
    gamma0 = max(rho_J / g1, rho_A / g2)
    rep.gamma0 = gamma0
    cAJ = rep.C_A * rep.C_J
    if gamma0 >= 1 or not math.isfinite(cAJ):
        rep.lemma3_bound = 0.0 if gamma0 >= 1 or not math.isfinite(cAJ) else None
        if gamma0 >= 1 and not scalar:
            notes.append(f"gamma0 = {gamma0:.6g} >= 1: no DoS frequency satisfies (bound Lemma 3)")
    else:
        rep.lemma3_bound = math.inf if cAJ <= 1.0 + 1e-15 else -math.log(gamma0) / math.log(cAJ)
    rep.theorem1_bound = math.inf if g2 <= g1 else -math.log(g1) / (math.log(g2) - math.log(g1))

    # --- scalar (Proposition 2) DoS-free quantities
    a = abs(float(A[0, 0])) if n == 1 else None
    if scalar:
        if not a > 1:
            viol.append(("scalar_unstable", f"Proposition 2 assumes |A| > 1, got {a:g}"))
        if a > 1 and 0 < rho_J < g1 < 1:
            rep.gamma2_scalar = scalar_gamma2(a, rho_J, g1)
            rep.scalar_dos_bound = scalar_dos_bound(a, rho_J)
            if abs(g2 - rep.gamma2_scalar) > 1e-4 * rep.gamma2_scalar:
                notes.append(f"gamma2 = {g2:g} differs from (gamma 2 DoS) = {rep.gamma2_scalar:.6g}: "
                             "(optimal) is not recovered; the condition (67) with this gamma2 is used")
        qratio = (a / g2) / (rho_J / g1) if rho_J > 0 else math.inf
        t1 = rep.theorem1_bound
        if rho_J == 0:
            # One-step consensus (e.g. consensus_gain on a complete graph): the
            # bound of (67), L / (ln(a/gamma2) + L) with L = ln(gamma1/rho_J),
            # tends to 1 as rho_J -> 0 (Lemma 1's own condition).
            t2 = 1.0
        else:
            t2 = (math.inf if qratio <= 1 or rho_J >= g1 else
                  -math.log(rho_J / g1) / (math.log(a / g2) - math.log(rho_J / g1)))
        rep.scalar_consensus_bound = min(t1, t2)

    # --- DoS
    dosc, info = _dos_from(dos, horizon, dt)
    if dosc is None:
        notes.append("no DoS given: DoS-dependent quantities and conditions not evaluated")
        for k in ("1/T + Delta/tau_D < 1 (Lemma 1)", "Delta/tau_D < lemma3_bound", "DoS consensus bound"):
            cond[k] = None
    else:
        rep.eta, rep.tau_D, rep.kappa, rep.T = dosc.eta, dosc.tau_D, dosc.kappa, dosc.T
        rep.dos_n = info.get("n")
        rep.dos_jammed_time = info.get("jammed_time")
        rep.M_observed = info.get("M_observed")
        dtau = dt / dosc.tau_D
        level = dtau + 1.0 / dosc.T
        rep.delta_over_tau_D, rep.dos_level = dtau, level
        rep.M_bound = max_consecutive_losses(dosc, dt)
        cond["1/T + Delta/tau_D < 1 (Lemma 1)"] = level < 1
        if not level < 1:
            viol.append(("dos_lemma1", f"1/T + Delta/tau_D = {level:.6g} >= 1: Lemma 1 gives no "
                         "successful transmissions (DoS may never end)"))
        if scalar:
            cond["Delta/tau_D < lemma3_bound"] = None  # Prop 2: no frequency constraint (Remark 2)
            ok = rep.scalar_consensus_bound is not None and level < rep.scalar_consensus_bound
            cond["DoS consensus bound"] = ok
            if not ok:
                viol.append(("dos_consensus", f"1/T + Delta/tau_D = {level:.6g} must be < "
                             f"{_fmt(rep.scalar_consensus_bound)} (67)"))
        else:
            ok3 = dtau < rep.lemma3_bound
            cond["Delta/tau_D < lemma3_bound"] = ok3
            if not ok3:
                viol.append(("dos_frequency", f"Delta/tau_D = {dtau:.6g} must be < {_fmt(rep.lemma3_bound)} "
                             "(bound Lemma 3)"))
            ok1 = level < rep.theorem1_bound
            cond["DoS consensus bound"] = ok1
            if not ok1:
                viol.append(("dos_consensus", f"1/T + Delta/tau_D = {level:.6g} must be < "
                             f"{_fmt(rep.theorem1_bound)} (DoS bound)"))
            if math.isfinite(cAJ):
                rep.gamma3 = _power(cAJ, dtau) * gamma0
                rep.C_1 = _power(cAJ, dosc.eta)

    # --- norms of the network matrices (2-norm via the Laplacian eigenbasis)
    rep.norm_L = float(lam[-1]) * _norm2(BK)
    rep.norm_H = max(_norm2(A + li * BK) for li in lam)
    rep.norm_P = max(_norm2(li * BK - FC) for li in lam)
    rep.norm_AFC_inf = _norm_inf(np.hstack([A, FC]))
    Ls = sp.kron(sp.csr_matrix(Lg), sp.csr_matrix(BK))
    Hs = sp.kron(sp.identity(N), sp.csr_matrix(A)) + Ls
    rep.norm_LH_inf = _norm_inf(sp.hstack([Ls, Hs]).tocsr())

    # --- quantizer requirements
    if C_x0 is None:
        cand = float(np.max(np.abs(scenario.x0))) if hasattr(scenario, "x0") else None
        notes.append("C_x0 not given: quantizer requirement not evaluated"
                     + (f" (the scenario's x0 has max |x_i(0)| = {cand:.6g})" if cand is not None else ""))
        cond["quantizer range R sufficient"] = None
    else:
        if isinstance(C_x0, bool) or not isinstance(C_x0, numbers.Real) or not 0 < float(C_x0) < math.inf:
            raise ConfigError("C_x0", f"expected a finite real > 0, got {C_x0!r}")
        cx = float(C_x0)
        rep.C_x0 = cx
        if hasattr(scenario, "x0") and float(np.max(np.abs(scenario.x0))) > cx:
            viol.append(("C_x0", f"the scenario's x0 has max |x_i(0)| = {float(np.max(np.abs(scenario.x0))):.6g} "
                         f"> C_x0 = {cx:g}"))
        r = cx / theta0
        rhs = None
        if scalar:
            if dosc is not None and rep.M_bound is not None and rho_J > 0:
                qratio = (a / g2) / (rho_J / g1)
                lev = rep.dos_level
                if qratio >= 1:
                    C6 = _power(qratio, (dosc.kappa + dosc.eta * dt) / dt)
                    g4 = _power(qratio, lev) * rho_J / g1
                else:
                    # Every step contracts by at most rho(J)/gamma1 (both factors are <= it).
                    C6, g4 = 1.0, rho_J / g1
                rep.C_6, rep.gamma4 = C6, g4
                if g4 < 1:
                    # The paper prints C_7 = max{2 C_6 C_x0/theta0, C_6 sigma/(gamma1^2 (1 - gamma4))},
                    # but the bound (50) it substitutes, ||xi_c2|| <= ||L|| sqrt(Nn) sigma/gamma1^2,
                    # carries ||L|| (as C_3 of Lemma 3 does): the equation is followed here
                    # (docs/theory.md); without it the required range is ||L|| times too small.
                    C7 = max(2 * C6 * r, C6 * rep.norm_L * sigma / (g1 ** 2 * (1 - g4)))
                    rep.C_7 = C7
                    rep.zeta = _power(max(1.0, a / g2), rep.M_bound)
                    rhs = rep.zeta * rep.norm_LH_inf * C7 * math.sqrt(N)
                else:
                    notes.append(f"gamma4 = {g4:.6g} >= 1 ((64) fails): C_7 and the quantizer requirement "
                                 "of Proposition 2 are undefined for this DoS")
            elif dosc is not None and rep.M_bound is None:
                notes.append("no bound on consecutive losses (1/T + Delta/tau_D >= 1): zeta undefined")
        else:
            zeta = max(1.0, rep.C_4 * rep.norm_AFC_inf / g2)
            rep.zeta = zeta
            C2 = 0.0 if measured else rep.C_2
            if rep.gamma3 is not None and rep.gamma3 < 1 and math.isfinite(C2) and math.isfinite(rep.C_A):
                C3 = max(2 * rep.C_1 * r,
                         rep.C_1 * rep.C_A * rep.norm_L / (1 - rep.gamma3) * (sigma / g1 ** 2 + C2 * r / g1))
                rep.C_3 = C3
                nAFC = 0.0 if measured else _norm2(AFC)
                C5 = math.sqrt((C3 * rep.norm_L + rep.norm_H * sigma / g1 + rep.norm_P * C2 * r) ** 2
                               + nAFC ** 2 * C2 ** 2 * r ** 2)
                rep.C_5 = C5
                rhs = zeta * C5 * math.sqrt(N * n)
            elif rep.gamma3 is not None and rep.gamma3 >= 1:
                notes.append(f"gamma3 = {rep.gamma3:.6g} >= 1 (bound Lemma 3 fails): C_3 undefined")
        if rhs is not None and not math.isfinite(rhs):
            rep.quantizer_rhs = rhs
            cond["quantizer range R sufficient"] = False
            viol.append(("quantizer_range", f"the requirement on (2R+1) sigma is {rhs} for this DoS (the "
                         "constants overflow): no finite R is sufficient by the theorem"))
        elif rhs is not None:
            rep.quantizer_rhs = rhs
            Rreq = max(1, math.ceil((rhs / sigma - 1) / 2 - 1e-12))
            rep.R_required = Rreq
            rep.bits_required = math.ceil(math.log2(2 * Rreq + 1))
            okR = (2 * scenario.R + 1) * sigma >= rhs
            cond["quantizer range R sufficient"] = okR
            if not okR:
                viol.append(("quantizer_range", f"(2R+1) sigma = {(2 * scenario.R + 1) * sigma:.6g} < {rhs:.6g}: "
                             f"R >= {Rreq} ({rep.bits_required} bits) is needed"))
        else:
            cond["quantizer range R sufficient"] = None
    return rep
