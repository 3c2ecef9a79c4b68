"""What the attacker may jam: a jammed fraction of instants, or the paper's (eta, tau_D, kappa, T).

Two checks of one budget:

* :meth:`Budget.admissible` — vectorised over many masks (thousands per
  generation of the search), in instants, with the same model of a mask as
  :meth:`qcdos.dos.DosSchedule.from_steps` (each jammed instant charged one
  sampling period, one interval per maximal run);
* :meth:`Budget.verify` — one mask, with the DoS measurement code of
  :mod:`qcdos.dos` (``DosSchedule.from_steps(...).statistics`` for the jammed
  count, ``fit_eta`` / ``fit_kappa`` for Assumptions 1 and 2). Every schedule
  the search returns passes it (:func:`qcdos.adversary.attack` refuses to
  return one that does not).

The vectorised check computes the same windows as the fits (the paper's
windows inside ``[Delta, horizon]``; the last instant's interval is clipped at
the horizon), so the two agree up to rounding; a tolerance of 1e-9 absorbs it.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass

import numpy as np

from ..dos import DosSchedule
from ..dos_families import budget_masks, fraction_masks
from ..errors import ConfigError

__all__ = ["Budget"]

#: Slack on the budget constants: the instant-level windows and the fits in seconds round differently.
TOLERANCE = 1e-9


def _positive(field, value, *, allow_inf=False, minimum=0.0, strict=False):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or math.isnan(float(value)):
        raise ConfigError(field, f"expected a real number, got {value!r}")
    v = float(value)
    if (v <= minimum if strict else v < minimum) or (math.isinf(v) and not allow_inf):
        raise ConfigError(field, f"expected a {'finite ' if not allow_inf else ''}number "
                                 f"{'>' if strict else '>='} {minimum:g}, got {value!r}")
    return v


@dataclass(frozen=True)
class Budget:
    """The attacker's budget over ``steps`` instants of period ``delta_t``.

    Attributes
    ----------
    kind : {"fraction", "paper"}
        ``"fraction"``: at most ``jammed`` jammed instants among k = 1..steps.
        ``"paper"``: Assumptions 1 and 2 with (``eta``, ``tau_D``, ``kappa``,
        ``T``) on every window of ``[Delta, steps * Delta]``.
    steps : int
    delta_t : float
    jammed : int or None
        The fraction budget's count, ``floor(fraction * steps)``.
    eta, tau_D, kappa, T : float or None
        The paper's budget (seconds for ``tau_D`` and ``kappa``).
    """

    kind: str
    steps: int
    delta_t: float
    jammed: int | None = None
    eta: float | None = None
    tau_D: float | None = None
    kappa: float | None = None
    T: float | None = None

    @classmethod
    def fraction(cls, fraction: float, steps: int, delta_t: float) -> "Budget":
        """At most ``floor(fraction * steps)`` jammed instants."""
        f = _positive("budget.fraction", fraction)
        if f > 1:
            raise ConfigError("budget.fraction", f"expected a fraction in [0, 1], got {fraction!r}")
        steps = _steps(steps)
        return cls("fraction", steps, _positive("delta_t", delta_t, strict=True),
                   jammed=int(math.floor(f * steps + 1e-9)))

    @classmethod
    def paper(cls, eta: float, tau_D: float, kappa: float, T: float, steps: int, delta_t: float) -> "Budget":
        """Assumption 1 (``n(tau, t) <= eta + (t - tau)/tau_D``) and Assumption 2
        (``|Xi(tau, t)| <= kappa + (t - tau)/T``) on every window."""
        return cls("paper", _steps(steps), _positive("delta_t", delta_t, strict=True),
                   eta=_positive("budget.eta", eta), tau_D=_positive("budget.tau_D", tau_D, strict=True, allow_inf=True),
                   kappa=_positive("budget.kappa", kappa),
                   T=_positive("budget.T", T, strict=True, minimum=1.0, allow_inf=True))

    @property
    def horizon(self) -> float:
        return self.steps * self.delta_t

    def describe(self) -> str:
        if self.kind == "fraction":
            return f"at most {self.jammed} of {self.steps} instants jammed (fraction {self.jammed / self.steps:.4g})"
        return (f"eta = {self.eta:g}, tau_D = {self.tau_D:g} s, kappa = {self.kappa:g} s, T = {self.T:g} "
                f"over {self.horizon:g} s")

    def to_dict(self) -> dict:
        return {k: v for k, v in asdict(self).items() if v is not None}

    # ------------------------------------------------------------------ checks

    def admissible(self, masks: np.ndarray) -> np.ndarray:
        """Per row of a (runs, steps + 1) boolean array: whether the mask is within the budget."""
        m = np.atleast_2d(np.asarray(masks, dtype=bool))
        if m.shape[1] != self.steps + 1:
            raise ConfigError("masks", f"expected masks over {self.steps + 1} instants, got {m.shape[1]}")
        ok = ~m[:, 0]
        if self.kind == "fraction":
            return ok & (m[:, 1:].sum(axis=1) <= self.jammed)
        return ok & (self._eta_needed(m) <= self.eta + TOLERANCE) & (self._kappa_needed(m) <= self.kappa + TOLERANCE)

    def _eta_needed(self, m: np.ndarray) -> np.ndarray:
        """Smallest eta per mask (DosSchedule.fit_eta on the instants): max over start
        instants a <= b of (starts in [a, b]) - (b - a) Delta / tau_D."""
        starts = m[:, 1:] & ~m[:, :-1]  # instant k >= 1 starts a run
        if math.isinf(self.tau_D):
            return starts.sum(axis=1).astype(float)
        rate = self.delta_t / self.tau_D
        k = np.arange(1, self.steps + 1, dtype=float)
        count = np.cumsum(starts, axis=1)
        left = np.where(starts, rate * k - (count - 1), -np.inf)
        best_left = np.maximum.accumulate(left, axis=1)
        value = np.where(starts, count - rate * k + best_left, -np.inf)
        return np.maximum(0.0, value.max(axis=1, initial=-np.inf))

    def _kappa_needed(self, m: np.ndarray) -> np.ndarray:
        """Smallest kappa per mask (DosSchedule.fit_kappa on the instants): the largest
        window sum of Delta (1 - 1/T) per jammed instant and -Delta/T per free one
        (Kadane, one vector step per instant); the interval of instant k = steps
        ends at the horizon, so it counts for no DoS time."""
        r = 0.0 if math.isinf(self.T) else 1.0 / self.T
        jam = m[:, 1:]
        w = np.where(jam, self.delta_t * (1.0 - r), -self.delta_t * r)
        w[:, -1] = np.where(jam[:, -1], 0.0, w[:, -1])
        run = np.full(m.shape[0], -np.inf)
        best = np.zeros(m.shape[0])
        for k in range(w.shape[1]):
            run = np.maximum(run, 0.0) + w[:, k]
            best = np.maximum(best, np.where(jam[:, k], run, best))
        return best

    def verify(self, mask) -> dict:
        """Measure one mask with :mod:`qcdos.dos` and compare with the budget.

        Returns
        -------
        dict
            ``admissible`` (bool) and what was measured: ``jammed_instants``,
            ``bursts``, ``level`` and, for the paper's budget, the fitted
            ``eta`` and ``kappa`` for this budget's ``tau_D`` and ``T``.
        """
        mask = np.asarray(mask, dtype=bool)
        sched = DosSchedule.from_steps(mask, self.delta_t)
        st = sched.statistics(self.horizon, self.delta_t)
        out = {"jammed_instants": int(st.jammed_instants), "bursts": int(st.n), "level": float(st.level),
               "jammed_fraction": float(st.jammed_fraction)}
        if self.kind == "fraction":
            out["admissible"] = bool(st.jammed_instants <= self.jammed)
        else:
            eta = sched.fit_eta(self.tau_D, self.horizon, self.delta_t)
            kappa = sched.fit_kappa(self.T, self.horizon, self.delta_t)
            out.update(eta=eta, kappa=kappa, admissible=bool(eta <= self.eta + TOLERANCE
                                                             and kappa <= self.kappa + TOLERANCE))
        return out

    # ---------------------------------------------------------- random attackers

    def random_masks(self, seeds, *, burst: float = 3.0, p_start: float = 0.5, p_continue: float = 0.8) -> np.ndarray:
        """Random DoS spending the same budget, one mask per seed.

        ``"fraction"``: exactly ``jammed`` instants in bursts of mean length
        ``burst``, uniform over all such masks (family ``fraction``).
        ``"paper"``: the family ``budget``, an attacker that starts (continues)
        a burst with probability ``p_start`` (``p_continue``) whenever the
        budget allows it.
        """
        seeds = np.asarray(list(seeds), dtype=np.uint64)
        if self.kind == "fraction":
            if self.jammed == 0:
                return np.zeros((seeds.size, self.steps + 1), bool)
            return fraction_masks(self.steps, self.jammed / self.steps, seeds, burst=min(burst, self.jammed))
        return budget_masks(self.steps, self.eta, self.tau_D, self.kappa, self.T, self.delta_t, seeds,
                            p_start=p_start, p_continue=p_continue)


def _steps(steps) -> int:
    if isinstance(steps, bool) or not isinstance(steps, numbers.Integral) or steps < 1:
        raise ConfigError("steps", f"expected an integer >= 1, got {steps!r}")
    return int(steps)
