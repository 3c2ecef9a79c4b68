"""Transient constants C_A, C_J, C_2, C_4 of Lemma 3 and Theorem 1.

The paper's constants are the smallest C with ``||(M/g)^k|| <= C (rho(M)/g)^k``
for all k >= 0. The factor g cancels, so

    C(M) = sup_{k >= 0} ||M^k|| / rho(M)^k      (2-norm),

computed by :func:`transient_constant` with a certified stopping rule (see its
docstring). When a peripheral eigenvalue (modulus rho(M)) is defective the
ratio grows without bound and the constant is reported as ``inf`` with the
reason; it is never silently replaced by a number.
"""

from __future__ import annotations

# SciPy is imported inside the functions that use it, so that `import qcdos.design` stays cheap.

import math
import warnings
from dataclasses import dataclass, fields
from typing import Mapping

import numpy as np

from .._util import from_json_value, json_value
from ..errors import ConfigError
from .linalg import as_matrix, norm2, spectral_radius

__all__ = ["TransientConstant", "transient_constant", "block_transient_constant"]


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
        return {f.name: json_value(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls, d: Mapping) -> "TransientConstant":
        kw = {f.name: from_json_value(d[f.name]) for f in fields(cls)}
        return cls(**kw)


def _infinite(reason: str, rho: float) -> TransientConstant:
    return TransientConstant(math.inf, math.inf, math.inf, True, False, reason, 0, 0, rho)


def transient_constant(M, *, rtol: float = 1e-12, peripheral_tol: float = 1e-9,
                       rank_tol: float = 1e-7, defect_tol: float = 1e-5, max_iter: int = 200_000,
                       max_period: int = 1000) -> TransientConstant:
    """Smallest C with ``||M^k|| <= C rho(M)^k`` for all k >= 0 (2-norm).

    This is the paper's C_A, C_J, C_2, C_4: ``||(M/g)^k|| <= C (rho(M)/g)^k``
    for any g > 0 is the same inequality, so C does not depend on gamma.

    *Method and stopping rule.* Let ``Mn = M / rho(M)``. A complex Schur form, reordered so the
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
    import scipy.linalg as sla
    M = as_matrix("M", M)
    if M.shape[0] != M.shape[1]:
        raise ConfigError("M", f"expected a square matrix, got shape {M.shape}")
    m = M.shape[0]
    rho = spectral_radius(M)
    normM = norm2(M)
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
            Pmax = max(Pmax, norm2(Pk))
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
        mk = norm2(Mk)
        nk = norm2(Nk)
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
        bound = float(np.linalg.cond(V)) * norm2(Z1) * norm2(Wrows)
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
    slack = 2 * norm2(Emu) * np.pi / grid
    return best + slack, best, (f"peripheral eigenvalues rotate by an irrational angle: limsup enclosed to "
                                f"{slack:.2e} by a {grid}-point grid (Lipschitz bound)")


#: Above this total size (N·n) C_J is computed block by block.
_BLOCKWISE_FROM = 64


def block_transient_constant(blocks: list[np.ndarray], **kw) -> TransientConstant:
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
    import scipy.linalg as sla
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
