"""The DoS constants of Assumptions 1 and 2 and the bound M on consecutive losses.

Assumption 1 (frequency): at most ``eta + tau/tau_D`` off/on transitions in
any window of length tau. Assumption 2 (duration): at most ``kappa + tau/T``
seconds of DoS in any such window. With sampling period Delta, Lemma 1 needs
``1/T + Delta/tau_D < 1``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from ..errors import ConfigError, DesignError

__all__ = ["DosConstants", "max_consecutive_losses", "dos_constants_from"]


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


def dos_constants_from(dos, horizon, delta_t) -> tuple[DosConstants | None, dict]:
    """(constants, info) from a DosConstants, a DosSchedule (duck-typed) or None.

    A schedule is averaged over ``[0, horizon]`` (default: its own ``horizon``)
    as in Section IV: tau_D and T from its statistics, the smallest eta and
    kappa fitted; ``info`` holds the statistics the report shows (n, |Xi|,
    level, the observed M). Constants are used as given (``info`` empty).
    """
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
