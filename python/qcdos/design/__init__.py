"""Design calculator: the constants, bounds and checks of the paper's Sections III-IV.

Given a :class:`~qcdos.scenario.Scenario` (and optionally the DoS it must
survive), :func:`analyze` computes every quantity the paper's Lemma 3,
Theorem 1 and Proposition 2 use, says which of the paper's conditions hold,
and names every assumption the scenario breaks. Helpers design the gains the
paper assumes exist (:func:`consensus_gain`, :func:`observer_gain`) and the
scalar-agent quantities of Proposition 2 (:func:`scalar_gamma2`,
:func:`scalar_dos_bound`).

Modules
-------
``linalg``         spectral radius, norms, PBH tests
``graph``          Laplacian spectra (lambda_2, lambda_N)
``transient``      the transient constants C_A, C_J, C_2, C_4
``dos_constants``  the constants of Assumptions 1-2 and the bound M on consecutive losses
``gains``          consensus gain K (modified Riccati) and observer gain F (pole placement)
``report``         :class:`DesignReport`, its table and JSON form
``steps``          the steps both routes of :func:`analyze` share
``theorem1``       the general route (Lemma 3, Theorem 1)
``proposition2``   the scalar route (Proposition 2) and its gamma2 and DoS bound
``analysis``       :func:`analyze`, which picks the route

``docs/architecture.md`` says which equation each module computes.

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

from .analysis import analyze
from .dos_constants import DosConstants, max_consecutive_losses
from .gains import consensus_gain, observer_gain
from .graph import DENSE_EIGEN_LIMIT, laplacian_eigenvalues, laplacian_extremes
from .linalg import spectral_radius
from .proposition2 import scalar_dos_bound, scalar_gamma2
from .report import DesignReport
from .transient import TransientConstant, transient_constant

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
    "laplacian_extremes",
    "DENSE_EIGEN_LIMIT",
]
