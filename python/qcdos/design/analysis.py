"""The design calculator's entry point: :func:`analyze` and its choice of route."""

from __future__ import annotations

from ..errors import ConfigError
from .proposition2 import analyze_proposition2
from .report import DesignReport
from .theorem1 import analyze_theorem1

__all__ = ["analyze"]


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
    use Lemma 3 and Theorem 1 (:func:`~qcdos.design.theorem1.analyze_theorem1`,
    :func:`~qcdos.design.proposition2.analyze_proposition2`). With ``F is None``
    and n > 1 the observer error is identically zero: the C_2 terms vanish and
    C_4 reduces to C_A.

    ``report.conditions`` says whether each inequality holds; a bound is
    established only where ``report.established(name)`` is True, i.e. where
    the conditions it rests on hold too (``report.unmet_prerequisites`` lists
    what fails otherwise).
    """
    for attr in ("A", "B", "C", "K", "laplacian", "gamma1", "gamma2", "sigma", "theta0", "R", "delta_t"):
        if not hasattr(scenario, attr):
            raise ConfigError("scenario", f"expected a qcdos.Scenario, got {type(scenario).__name__}")
    scalar = scenario.A.shape[0] == 1 and scenario.F is None
    route = analyze_proposition2 if scalar else analyze_theorem1
    return route(scenario, dos, C_x0=C_x0, horizon=horizon)
