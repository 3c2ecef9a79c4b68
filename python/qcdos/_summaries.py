"""Run summaries and their outcome classes (re-exported by :mod:`qcdos.batch`).

:func:`summarize` computes from a trace what :func:`qcdos.batch.simulate_many`
computes in C++ (the measured fields); :func:`classify` derives the verdict
fields from measured fields, for one run or arrays of runs. See
:mod:`qcdos.batch` ("Outcomes").
"""

from __future__ import annotations

import numbers

import numpy as np

from .errors import ConfigError
from .trace import Trace, sequential_mean

__all__ = ["summarize", "classify", "check_verdict", "SUMMARY_FIELDS", "MEASURED_FIELDS", "VERDICT_FIELDS",
           "OUTCOMES", "CONSENSUS_THRESHOLD", "DIVERGENCE_RATIO"]

#: Default threshold on the disagreement ratio below which a run has converged.
CONSENSUS_THRESHOLD = 1e-2
#: Default ratio above which a run has diverged (the disagreement grew).
DIVERGENCE_RATIO = 1.0

#: What a run measured (C++ or :func:`summarize`), before any verdict.
MEASURED_FIELDS = ("disagreement0", "disagreement_final", "ratio", "max_index", "overflow_count",
                   "theta_min", "theta_max", "overflow_first", "resolution_lost_from", "resolution_lost_final",
                   "last_resolved", "disagreement_resolved", "nonfinite_from", "every_instant")
#: What :func:`classify` derives from them with a verdict (threshold, divergence, allow_overflow).
VERDICT_FIELDS = ("ratio_resolved", "converged", "saturated", "not_converged", "diverged", "resolution_lost",
                  "outcome", "consensus")
SUMMARY_FIELDS = MEASURED_FIELDS + VERDICT_FIELDS
#: The ``outcome`` labels, in the order of precedence :func:`classify` applies.
OUTCOMES = ("diverged", "saturated", "converged", "resolution_lost", "not_converged")


def disagreement_at(x: np.ndarray) -> float:
    """max |x_i - mean_j x_j| at one instant; the mean is the left-to-right sum / N (as in C++)."""
    mean = sequential_mean(x.T)  # per component, summed over agents left to right in the working dtype
    return float(np.abs(x - mean).max())


def check_verdict(threshold, divergence, allow_overflow) -> tuple[float, float, bool]:
    if isinstance(threshold, bool) or not isinstance(threshold, numbers.Real) or not float(threshold) > 0:
        raise ConfigError("threshold", f"expected a real number > 0, got {threshold!r}")
    if isinstance(divergence, bool) or not isinstance(divergence, numbers.Real) \
            or not float(threshold) <= float(divergence) < float("inf"):
        raise ConfigError("divergence", f"expected a finite real number >= threshold = {float(threshold):g}, "
                                        f"got {divergence!r}")
    if not isinstance(allow_overflow, (bool, np.bool_)):
        raise ConfigError("allow_overflow", f"expected True or False, got {allow_overflow!r}")
    return float(threshold), float(divergence), bool(allow_overflow)


def classify(measured: dict, threshold: float = CONSENSUS_THRESHOLD, divergence: float = DIVERGENCE_RATIO,
             allow_overflow: bool = True) -> dict:
    """The verdict fields of runs from their measured fields (scalars or arrays).

    Parameters
    ----------
    measured : dict
        At least ``disagreement0``, ``disagreement_resolved``, ``last_resolved``,
        ``overflow_count``, ``nonfinite_from``, ``resolution_lost_from`` and
        ``resolution_lost_final``, as :func:`simulate_many` and
        :func:`summarize` return them (a stored study table works too, so a
        study can be judged again with another verdict without rerunning it).
    threshold : float
        A run has **converged** when ``ratio_resolved < threshold``.
    divergence : float
        A run has **diverged** when its state became non-finite or
        ``ratio_resolved > divergence`` (default 1: the disagreement grew).
    allow_overflow : bool
        Whether a converged run whose encoders saturated still counts as
        ``consensus`` (default True). False restores the rule of earlier
        versions, "no overflow at all".

    Returns
    -------
    dict
        ``ratio_resolved``: disagreement at ``last_resolved`` over
        ``disagreement0`` (0 if both are 0, inf if only the first is, NaN if
        no instant is resolved); booleans ``converged``, ``saturated``
        (``overflow_count > 0``), ``diverged``, ``not_converged`` (neither
        converged nor diverged), ``resolution_lost`` (at some instant); the
        label ``outcome``, the first that applies of :data:`OUTCOMES`:
        ``"diverged"``, ``"saturated"`` (the encoders overflowed; whether the
        run converged anyway is in ``converged``), ``"converged"``,
        ``"resolution_lost"`` (not converged when the float type stopped
        resolving the disagreement for good, so no verdict is possible), else
        ``"not_converged"`` (within the horizon); and
        ``consensus = converged and (allow_overflow or not saturated)``.
    """
    threshold, divergence, allow_overflow = check_verdict(threshold, divergence, allow_overflow)
    scalar = np.ndim(measured["disagreement0"]) == 0
    get = lambda k: np.atleast_1d(np.asarray(measured[k]))  # noqa: E731
    d0 = get("disagreement0").astype(np.float64)
    dres = get("disagreement_resolved").astype(np.float64)
    last = get("last_resolved").astype(np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(d0 == 0.0, np.where(dres == 0.0, 0.0, np.inf), dres / np.where(d0 == 0.0, 1.0, d0))
    ratio = np.where(last < 0, np.nan, ratio)
    converged = ratio < threshold
    saturated = get("overflow_count").astype(np.int64) > 0
    diverged = (get("nonfinite_from").astype(np.int64) >= 0) | (ratio > divergence)
    lost = get("resolution_lost_from").astype(np.int64) >= 0
    lost_final = get("resolution_lost_final").astype(bool)
    not_converged = ~converged & ~diverged
    # The label as an index into OUTCOMES, then one lookup: nested np.where on
    # strings built a string array per level (most of this function's time).
    code = np.where(diverged, 0, np.where(saturated, 1, np.where(
        converged, 2, np.where(lost_final | (last < 0), 3, 4))))
    outcome = np.array(OUTCOMES)[code]
    consensus = converged & (allow_overflow | ~saturated)
    out = {"ratio_resolved": ratio, "converged": converged, "saturated": saturated,
           "not_converged": not_converged, "diverged": diverged, "resolution_lost": lost,
           "outcome": outcome.astype("<U15"), "consensus": consensus}
    if scalar:
        return {k: (str(v[0]) if k == "outcome" else v[0].item()) for k, v in out.items()}
    return out


def summarize(trace: Trace, threshold: float = CONSENSUS_THRESHOLD, divergence: float = DIVERGENCE_RATIO,
              allow_overflow: bool = True) -> dict:
    """The summary :func:`simulate_many` computes in C++, from a trace.

    Measured keys (:data:`MEASURED_FIELDS`): ``disagreement0`` and
    ``disagreement_final`` (max_i,c |delta_ic| at k = 0 and k = steps, mean
    over agents summed left to right), ``ratio`` = disagreement_final /
    disagreement0 (0 if both are 0, inf if only the first is; raw, possibly
    rounding noise), ``max_index`` (max |z|), ``overflow_count`` (agent-instants
    with a saturated encoder), ``theta_min``/``theta_max``, ``overflow_first``
    (first instant with an overflow, -1: none), ``resolution_lost_from`` (first
    instant of :attr:`Trace.resolution_lost`, -1: none),
    ``resolution_lost_final``, ``last_resolved`` (last instant not flagged, -1:
    none) and ``disagreement_resolved`` (the disagreement there, NaN if none),
    ``nonfinite_from`` (first instant with a non-finite state, -1: none),
    ``every_instant`` (True: every instant was checked).

    Verdict keys (:data:`VERDICT_FIELDS`): see :func:`classify`, which gets
    ``threshold``, ``divergence`` and ``allow_overflow``.

    .. versionchanged:: 0.2
       ``consensus`` is decided on the ratio at the last resolved instant and,
       by default, no longer false because of one quantizer overflow
       (``allow_overflow=False`` restores that rule).
    """
    trace.require("z")
    check_verdict(threshold, divergence, allow_overflow)
    d0 = disagreement_at(trace.x[0])
    df = disagreement_at(trace.x[-1])
    if d0 == 0.0:
        ratio = 0.0 if df == 0.0 else float("inf")
    else:
        ratio = df / d0
    ov = int(np.count_nonzero(trace.overflow))
    theta = np.asarray(trace.theta, dtype=np.float64)
    lost = np.asarray(trace.resolution_lost, dtype=bool)
    ov_at = np.flatnonzero(np.asarray(trace.overflow, bool).any(axis=1))
    lost_at, kept_at = np.flatnonzero(lost), np.flatnonzero(~lost)
    nonfinite_at = np.flatnonzero(~np.isfinite(trace.x).all(axis=(1, 2)))
    last = int(kept_at[-1]) if kept_at.size else -1
    measured = {
        "disagreement0": d0,
        "disagreement_final": df,
        "ratio": ratio,
        "max_index": int(np.abs(trace.z.astype(np.int64)).max()) if trace.z.size else 0,
        "overflow_count": ov,
        "theta_min": float(theta.min()),
        "theta_max": float(theta.max()),
        "overflow_first": int(ov_at[0]) if ov_at.size else -1,
        "resolution_lost_from": int(lost_at[0]) if lost_at.size else -1,
        "resolution_lost_final": bool(lost[-1]),
        "last_resolved": last,
        "disagreement_resolved": disagreement_at(trace.x[last]) if last >= 0 else float("nan"),
        "nonfinite_from": int(nonfinite_at[0]) if nonfinite_at.size else -1,
        "every_instant": True,
    }
    measured.update(classify(measured, threshold, divergence, allow_overflow))
    return measured
