"""The scenario: agents, graph, gains, quantizer and zoom factors of one network.

A :class:`Scenario` is everything the paper's scheme needs except the DoS
signal. It is validated once, on construction; every consumer (simulators,
reference model, design calculator) can rely on its fields having the shapes
documented below.
"""

from __future__ import annotations

import math
import numbers
import sys
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ._util import check_real_entries as _check_real_entries
from ._util import real_matrix as _matrix  # the one converter, shared with qcdos.design
from .errors import ConfigError

if TYPE_CHECKING:
    import scipy.sparse as sp

__all__ = ["Scenario", "theta_upper_clamp"]


# scipy.sparse costs about half a second to import; `import qcdos` must not pay
# it, so it is imported on the first Scenario instead.
def _sparse():
    import scipy.sparse

    return scipy.sparse


def _issparse(value) -> bool:
    """scipy.sparse.issparse without importing scipy: no sparse matrix exists before scipy.sparse is loaded."""
    module = sys.modules.get("scipy.sparse")
    return module is not None and module.issparse(value)


def _positive_real(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(name, f"expected a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(name, f"must be finite, got {value!r}")
    if v <= 0:
        raise ConfigError(name, f"must be > 0, got {value!r}")
    return v



def theta_upper_clamp(R: int, sigma, dtype) -> np.floating:
    """The firmware's upper clamp of θ in ``dtype`` (``ZoomParameter::upper_clamp_for``).

    ``min(1/tiny, max / (2R+1) / (2σ))``: the largest θ for which the decoder
    step θ·2σ times any index |z| ≤ R stays finite, with a factor 2 to spare
    (after a long DoS an infinite step times a zero index would be NaN).
    Evaluated with the same IEEE operations as the C++ code, so the same bits.
    """
    dt_ = np.dtype(dtype)
    t = dt_.type
    fi = np.finfo(dt_)
    with np.errstate(over="ignore"):
        bound = t(fi.max) / t(2 * R + 1) / (t(2) * t(sigma))
    cap = t(1) / t(fi.tiny)
    return bound if bound < cap else cap

@dataclass(frozen=True, eq=False)
class Scenario:
    """A homogeneous network of linear agents running the paper's scheme.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Agent state matrix.
    B : array_like, shape (n, w)
        Input matrix.
    C : array_like, shape (v, n)
        Output matrix. With ``F=None`` it must be the identity (state measured).
    K : array_like, shape (w, n)
        Consensus feedback gain, u_i = K sum_j a_ij (x~_j - x~_i).
    laplacian : array_like or scipy.sparse matrix, shape (N, N)
        Weighted undirected Laplacian: symmetric, zero row sums, off-diagonal
        entries <= 0, connected graph.
    x0 : array_like, shape (N, n)
        Initial states x_i(0).
    gamma1 : float
        Zoom-in factor, 0 < gamma1 < 1 (used after successful instants).
    gamma2 : float
        Zoom-out factor, > 0 (used after jammed instants).
    theta0 : float
        Initial scale theta(0) > 0.
    sigma : float
        Quantizer step parameter sigma > 0.
    R : int
        Quantizer range, integer >= 1: indices are in [-R, R].
    F : array_like, shape (n, v), optional
        Observer gain. ``None`` means the state is measured directly (x^ = x,
        the paper's scalar case); then C must be the identity.
    delta_t : float, optional
        Sampling period Delta in seconds (default 0.1).

    Raises
    ------
    ConfigError
        Naming the first invalid field.

    Notes
    -----
    A scenario is immutable: the arrays it holds are float64 copies of the
    arguments and read-only (an assignment into one raises ``ValueError``).
    For other values use :meth:`replace`.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K: np.ndarray
    laplacian: np.ndarray | sp.csr_matrix
    x0: np.ndarray
    gamma1: float
    gamma2: float
    theta0: float
    sigma: float
    R: int
    F: np.ndarray | None = None
    delta_t: float = 0.1
    name: str = field(default="scenario", compare=False)

    def __post_init__(self):
        def set_(name, value):  # frozen dataclass
            # The validated arrays are the scenario's own copies, read-only: a
            # Scenario is immutable, and the compiled simulator keeps what it
            # derived from them between calls (an edit in place would not reach it).
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
            object.__setattr__(self, name, value)
        A = _matrix("A", self.A, (None, None))
        if A.shape[0] != A.shape[1]:
            raise ConfigError("A", f"expected a square matrix, got shape {A.shape}")
        n = A.shape[0]
        # Empty sizes would reach every consumer as a different error (or none): refused once here.
        if n < 1:
            raise ConfigError("A", "expected a state size n >= 1, got an empty matrix")
        B = _matrix("B", self.B, (n, None))
        w = B.shape[1]
        if w < 1:
            raise ConfigError("B", f"expected an input size w >= 1, got shape {B.shape}")
        C = _matrix("C", self.C, (None, n))
        v = C.shape[0]
        if v < 1:
            raise ConfigError("C", f"expected an output size v >= 1, got shape {C.shape}")
        K = _matrix("K", self.K, (w, n))
        if self.F is None:
            if v != n or not np.array_equal(C, np.eye(n)):
                raise ConfigError("C", "with F=None the state is measured directly, so C must be the identity")
            F = None
        else:
            F = _matrix("F", self.F, (n, v))
        set_("A", A), set_("B", B), set_("C", C), set_("K", K), set_("F", F)

        sp = _sparse()
        from scipy.sparse import csgraph

        lap = self.laplacian
        if sp.issparse(lap):
            if lap.dtype.kind not in "iuf":
                raise ConfigError("laplacian", f"expected a real matrix, got a sparse matrix of dtype {lap.dtype}")
            lap = sp.csr_matrix(lap, dtype=np.float64)
            if lap.shape[0] != lap.shape[1]:
                raise ConfigError("laplacian", f"expected a square matrix, got shape {lap.shape}")
            if not np.all(np.isfinite(lap.data)):
                raise ConfigError("laplacian", "contains NaN or Inf")
            asym = abs(lap - lap.T)
            if asym.nnz and asym.max() > 1e-12 * max(1.0, abs(lap).max()):
                raise ConfigError("laplacian", "must be symmetric (the paper's graph is undirected)")
            off = lap - sp.diags(lap.diagonal())
            if off.nnz and off.max() > 0:
                raise ConfigError("laplacian", "off-diagonal entries must be <= 0 (weights a_ij >= 0)")
            rowsum = np.asarray(lap.sum(axis=1)).ravel()
            scale = max(1.0, float(abs(lap).max()))
        else:
            lap = _matrix("laplacian", lap, (None, None))
            if lap.shape[0] != lap.shape[1]:
                raise ConfigError("laplacian", f"expected a square matrix, got shape {lap.shape}")
            scale = max(1.0, float(np.abs(lap).max()))
            if not np.allclose(lap, lap.T, rtol=0, atol=1e-12 * scale):
                raise ConfigError("laplacian", "must be symmetric (the paper's graph is undirected)")
            off = lap - np.diag(np.diag(lap))
            if np.any(off > 0):
                raise ConfigError("laplacian", "off-diagonal entries must be <= 0 (weights a_ij >= 0)")
            rowsum = lap.sum(axis=1)
        N = lap.shape[0]
        if N < 2:
            raise ConfigError("laplacian", f"needs at least 2 agents, got {N}")
        if np.any(np.abs(rowsum) > 1e-9 * scale):
            raise ConfigError("laplacian", "row sums must be zero (L = D - A_G)")
        ncomp, _ = csgraph.connected_components(sp.csr_matrix(off != 0), directed=False)
        if ncomp != 1:
            raise ConfigError("laplacian", f"the graph must be connected, it has {ncomp} components")
        set_("laplacian", lap)

        _check_real_entries("x0", self.x0)
        x0 = np.array(self.x0, dtype=np.float64)
        if n == 1 and x0.ndim == 1:
            x0 = x0.reshape(-1, 1)
        if x0.shape != (N, n):
            raise ConfigError("x0", f"expected shape ({N}, {n}) (agents, state size), got {x0.shape}")
        if not np.all(np.isfinite(x0)):
            raise ConfigError("x0", "contains NaN or Inf")
        set_("x0", x0)

        g1 = _positive_real("gamma1", self.gamma1)
        if not g1 < 1:
            raise ConfigError("gamma1", f"must satisfy 0 < gamma1 < 1, got {self.gamma1!r}")
        set_("gamma1", g1)
        set_("gamma2", _positive_real("gamma2", self.gamma2))
        set_("theta0", _positive_real("theta0", self.theta0))
        sigma = _positive_real("sigma", self.sigma)
        if sigma < np.finfo(np.float64).tiny:
            raise ConfigError("sigma", f"must be a normal number (>= {np.finfo(np.float64).tiny!r}), got {sigma!r}")
        set_("sigma", sigma)
        set_("delta_t", _positive_real("delta_t", self.delta_t))
        R = self.R
        if isinstance(R, bool):
            raise ConfigError("R", f"expected an integer >= 1, got {self.R!r}")
        if not isinstance(R, numbers.Integral):
            if isinstance(R, numbers.Real) and math.isfinite(float(R)) and float(R).is_integer():
                R = int(R)
            else:
                raise ConfigError("R", f"expected an integer >= 1, got {self.R!r}")
        if R < 1 or R > (1 << 23) - 1:
            raise ConfigError("R", f"expected an integer in [1, 2^23 - 1], got {self.R!r}")
        set_("R", int(R))

    def check_precision(self, dtype) -> None:
        """Raise :class:`ConfigError` naming the first parameter the working float type cannot hold.

        The scenario is validated in float64; a simulation in ``dtype`` (float32,
        say) rounds its parameters first, and the firmware (``AgentModel::configure``)
        then needs, in that type: finite matrices (and Laplacian), ``sigma`` normal with
        ``(2R+1)·sigma`` finite, θ0 within the zoom's clamps
        ``[tiny, theta_upper_clamp(R, sigma, dtype)]``, ``0 < gamma1 < 1`` and
        ``gamma2 > 0`` (``tiny``: the smallest normal number). Both backends
        apply these rules before they start, so they accept and refuse the same
        scenarios with the same message.

        Parameters
        ----------
        dtype : numpy.dtype or type
            float64 or float32.
        """
        dt_ = np.dtype(dtype)
        t = dt_.type
        tiny = t(np.finfo(dt_).tiny)
        with np.errstate(over="ignore", under="ignore", invalid="ignore"):
            for name in ("A", "B", "C", "F", "K"):
                m = getattr(self, name)
                if m is not None and not np.all(np.isfinite(np.asarray(m, dtype=np.float64).astype(dt_))):
                    raise ConfigError(name, f"has entries beyond the range of {dt_.name}")
            theta0, sigma, g1, g2 = t(self.theta0), t(self.sigma), t(self.gamma1), t(self.gamma2)
            levels_range = t(2 * self.R + 1) * sigma
            huge = theta_upper_clamp(self.R, sigma, dt_) if sigma >= tiny and np.isfinite(levels_range) else t(0)
        g = lambda v: f"{float(v):.8g}"  # noqa: E731 - the working-type value, printed plainly
        if not (sigma >= tiny and np.isfinite(levels_range)):
            raise ConfigError("sigma", f"{self.sigma!r} with R={self.R}: sigma must be a normal {dt_.name} "
                                       f"(>= {g(tiny)}) and (2R+1)*sigma finite in {dt_.name}")
        if not (tiny <= theta0 <= huge):
            raise ConfigError("theta0", f"{self.theta0!r} is {g(theta0)} in {dt_.name}, outside "
                                        f"[{g(tiny)}, {g(huge)}] (the zoom's clamps for sigma={self.sigma!r}, "
                                        f"R={self.R})")
        if not (t(0) < g1 < t(1)):
            raise ConfigError("gamma1", f"{self.gamma1!r} is {g(g1)} in {dt_.name}; 0 < gamma1 < 1 is needed")
        if not (g2 > t(0) and np.isfinite(g2)):
            raise ConfigError("gamma2", f"{self.gamma2!r} is {g(g2)} in {dt_.name}; a finite gamma2 > 0 is needed")
        lap = self.laplacian
        weights = lap.data if _issparse(lap) else np.asarray(lap)
        with np.errstate(over="ignore"):
            if not np.all(np.isfinite(weights.astype(dt_))):
                raise ConfigError("laplacian", f"has entries beyond the range of {dt_.name}")

    # Sizes -------------------------------------------------------------------
    @property
    def n(self) -> int:
        """State size."""
        return self.A.shape[0]

    @property
    def w(self) -> int:
        """Input size."""
        return self.B.shape[1]

    @property
    def v(self) -> int:
        """Output size."""
        return self.C.shape[0]

    @property
    def N(self) -> int:
        """Number of agents."""
        return self.laplacian.shape[0]

    @property
    def measured_state(self) -> bool:
        """True when x^ = x (no observer, ``F is None``)."""
        return self.F is None

    def laplacian_csr(self) -> sp.csr_matrix:
        """The Laplacian as a CSR matrix (a view-free copy for dense input)."""
        return _sparse().csr_matrix(self.laplacian)

    def adjacency_lists(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Neighbour lists in CSR form: (indptr, indices, weights a_ij), sorted by j.

        Every consumer iterates neighbours in this order, which makes sums over
        neighbours bit-identical between the C++ and the NumPy implementations.
        """
        cached = self.__dict__.get("_adjacency")
        if cached is None:
            sp = _sparse()
            lap = self.laplacian_csr()
            adj = -(lap - sp.diags(lap.diagonal()))
            adj = sp.csr_matrix(adj)
            adj.eliminate_zeros()
            adj.sort_indices()
            cached = tuple(np.ascontiguousarray(a, dtype=t) for a, t in
                           ((adj.indptr, np.int64), (adj.indices, np.int64), (adj.data, np.float64)))
            for a in cached:
                a.flags.writeable = False  # shared by every later call: read-only
            # The scenario is immutable, so the lists are computed once (a simulation
            # loop over many DoS schedules must not rebuild them every time).
            self.__dict__["_adjacency"] = cached
        return cached

    def replace(self, **changes) -> "Scenario":
        """A copy with some fields changed, validated again as a new scenario.

        Parameters
        ----------
        **changes
            Constructor arguments to change (``A``, ``B``, ``C``, ``K``,
            ``laplacian``, ``x0``, ``gamma1``, ``gamma2``, ``theta0``,
            ``sigma``, ``R``, ``F``, ``delta_t``, ``name``); the others are
            taken from this scenario.

        Returns
        -------
        Scenario
            The new scenario (this one is unchanged: scenarios are immutable).

        Raises
        ------
        ConfigError
            If a changed value is invalid, as the constructor would; an
            unknown name raises ``TypeError``.

        Examples
        --------
        >>> from qcdos import examples
        >>> smaller = examples.paper_general().scenario.replace(R=3, name="R3")
        >>> smaller.R, smaller.gamma1
        (3, 0.85)
        """
        fields = {k: getattr(self, k) for k in (
            "A", "B", "C", "K", "laplacian", "x0", "gamma1", "gamma2", "theta0", "sigma", "R", "F",
            "delta_t", "name")}
        fields.update(changes)
        return Scenario(**fields)
