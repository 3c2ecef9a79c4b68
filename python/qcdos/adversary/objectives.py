"""What the attacker maximises, computed from the arrays of many runs at once.

``disagreement``
    The disagreement ratio ``D(k*) / D(0)`` at the last instant ``k*`` whose
    disagreement the float type still resolves (``ratio_resolved`` of
    :func:`qcdos.batch.classify`), with ``D(k) = max_i,c |x_ic(k) - mean_j x_jc(k)|``;
    a run whose state became non-finite scores ``inf``.
``saturation``
    The peak quantizer input relative to the quantizer's range,
    ``max_k,i,c |chi_ic(k)| / ((2R + 1) sigma)`` with
    ``chi(k) = (x^(k) - A x~(k-1)) / theta(k-1)`` (the encoder's input, jammed
    instants included: the packet is formed either way). Above 1 an encoder
    saturated. Quantized modes only. Instants from the first one at which the
    float type no longer resolves chi (64 ulps of max(|x^|, |A x~|) over
    theta exceed ``CHI_NOISE`` sigma) are left out: with rho(A) > 1 the common
    mode grows like rho(A)^k and chi becomes rounding noise (the paper's general
    example, whose x0 has a non-zero mean, from k = 77 on), which would otherwise
    "saturate" without any DoS. ``overflows`` counts the resolved instants only
    (``overflows_all``: every instant).
``time``
    Time to consensus in instants: the first k from which ``D(j)/D(0)`` stays
    below ``threshold`` up to ``k*``; ``steps + 1`` when it never does.
    Ties (runs that never converge) are broken by the disagreement ratio.

Each score comes with a secondary one for ties (:func:`scores`); the search
ranks lexicographically.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError

#: Rounding noise allowed in the encoder input, in units of sigma (objective ``saturation``).
CHI_NOISE = 0.05

__all__ = ["CHI_NOISE", "OBJECTIVES", "scores", "summary_scores", "objective_label"]

OBJECTIVES = ("disagreement", "saturation", "time")

_LABELS = {"disagreement": "disagreement ratio D(k*)/D(0)",
           "saturation": "peak |chi| / ((2R+1) sigma)",
           "time": "instants to consensus (steps + 1: never)"}


def objective_label(objective: str) -> str:
    return _LABELS[objective]


def check_objective(objective, mode: str) -> str:
    if objective not in OBJECTIVES:
        raise ConfigError("objective", f"expected one of {', '.join(OBJECTIVES)}, got {objective!r}")
    if objective == "saturation" and mode == "unquantized":
        raise ConfigError("objective", "'saturation' needs a quantizer: mode='unquantized' has none")
    return objective


def _disagreement(x: np.ndarray) -> np.ndarray:
    """D(k) per run and instant, x of shape (runs, steps + 1, N, n); the mean summed left to right
    (np.cumsum) as the summaries compute it."""
    mean = np.cumsum(x, axis=2)[:, :, -1:, :] / x.shape[2]
    with np.errstate(invalid="ignore"):
        return np.abs(x - mean).max(axis=(2, 3))


def scores(objective: str, traces, scenario, threshold: float = 1e-2) -> tuple[np.ndarray, np.ndarray, dict]:
    """Primary and secondary score of every trace (higher is worse for the defender).

    Parameters
    ----------
    objective : {"disagreement", "saturation", "time"}
    traces : list of Trace
        Runs of one scenario (its A, R, sigma) with x^ and x~ recorded.
    scenario : Scenario
    threshold : float
        Consensus threshold on ``D(k)/D(0)`` (objective ``time``).

    Returns
    -------
    primary, secondary : ndarray of float
    details : dict of ndarray
        ``ratio`` (disagreement ratio at k*), ``peak`` (peak |chi| / ((2R+1) sigma),
        NaN without a quantizer), ``overflows`` (instants with a saturated encoder, among those whose
        chi is resolved), ``time``, ``overflows_all`` (every instant), ``chi_resolved_until`` (the last
        instant whose chi is resolved).
    """
    x = np.stack([t.x for t in traces]).astype(np.float64)
    runs, S1 = x.shape[0], x.shape[1]
    D = _disagreement(x)
    lost = np.stack([np.asarray(t.resolution_lost, bool) for t in traces])
    finite = np.isfinite(x).all(axis=(2, 3))
    resolved = ~lost & finite
    idx = np.arange(S1)
    last = np.where(resolved, idx, -1).max(axis=1)
    d0 = D[:, 0]
    dl = D[np.arange(runs), np.maximum(last, 0)]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(d0 == 0, np.where(dl == 0, 0.0, np.inf), dl / np.where(d0 == 0, 1.0, d0))
        rel = D / np.where(d0 == 0, 1.0, d0)[:, None]
    nonfinite = ~finite.all(axis=1)
    ratio = np.where(nonfinite | (last < 0), np.inf, ratio)
    # time: the first k after which rel stays below threshold up to last (instants beyond last: not judged)
    above = (rel >= threshold) | ~np.isfinite(rel)
    above = above & (idx[None, :] <= last[:, None])
    last_above = np.where(above, idx, -1).max(axis=1)
    time = np.where(ratio < threshold, last_above + 1, S1).astype(np.float64)
    overflow = np.stack([np.asarray(t.overflow, bool).any(axis=1) for t in traces])[:, 1:]
    overflows_all = overflow.sum(axis=1)
    overflows = overflows_all
    peak = np.full(runs, np.nan)
    chi_resolved_until = np.full(runs, S1 - 1)
    if traces[0].mode != "unquantized":
        xhat = np.stack([t.xhat for t in traces]).astype(np.float64)
        xt = np.stack([t.xtilde for t in traces]).astype(np.float64)
        theta = np.stack([t.theta for t in traces]).astype(np.float64)
        pred = xt[:, :-1] @ np.asarray(scenario.A, dtype=np.float64).T
        eps = np.finfo(traces[0].x.dtype).eps
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            chi = (np.abs(xhat[:, 1:] - pred) / theta[:, :-1, None, None]).max(axis=(2, 3))
            # The encoder's input is a difference of two large numbers once the common mode has grown
            # (rho(A) > 1): its rounding noise, allowed 64 ulps of the larger as trace.resolution_lost
            # does, must stay below CHI_NOISE * sigma, else the instant's |chi| (and an overflow there)
            # is rounding noise, not the attack's effect, and is left out.
            mag = np.maximum(np.abs(xhat[:, 1:]), np.abs(pred)).max(axis=(2, 3))
            noisy = ~(64 * eps * mag / theta[:, :-1] < CHI_NOISE * scenario.sigma)
        noisy = np.logical_or.accumulate(noisy, axis=1)  # from the first unresolved instant on
        chi_resolved_until = np.where(noisy.any(axis=1), noisy.argmax(axis=1), S1 - 1)
        chi = np.where(noisy, -np.inf, np.where(np.isfinite(chi), chi, np.inf))
        peak = chi.max(axis=1, initial=0.0) / ((2 * scenario.R + 1) * scenario.sigma)
        overflows = (overflow & ~noisy).sum(axis=1)
    logratio = np.log10(np.where(ratio > 0, ratio, 1e-300))
    if objective == "disagreement":
        primary, secondary = logratio, np.nan_to_num(peak, nan=0.0)
    elif objective == "saturation":
        primary, secondary = peak, overflows.astype(float)
    else:
        primary, secondary = time, logratio
    return primary, secondary, {"ratio": ratio, "peak": peak, "overflows": overflows, "time": time,
                                "overflows_all": overflows_all, "chi_resolved_until": chi_resolved_until}


def summary_scores(summary: dict) -> tuple[np.ndarray, np.ndarray, dict]:
    """The ``disagreement`` objective from :func:`qcdos.simulate_many` summaries
    (``ratio_resolved``; non-finite states and unresolved runs score ``inf``),
    secondary: the overflow count."""
    ratio = np.asarray(summary["ratio_resolved"], dtype=np.float64)
    bad = (np.asarray(summary["nonfinite_from"]) >= 0) | ~np.isfinite(ratio)
    ratio = np.where(bad, np.inf, ratio)
    overflows = np.asarray(summary["overflow_count"], dtype=np.int64)
    primary = np.log10(np.where(ratio > 0, ratio, 1e-300))
    nan = np.full(ratio.shape, np.nan)
    return primary, overflows.astype(float), {"ratio": ratio, "peak": nan, "overflows": overflows, "time": nan,
                                              "overflows_all": overflows, "chi_resolved_until": nan}
