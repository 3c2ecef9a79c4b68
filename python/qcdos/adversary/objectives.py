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
    saturated. Quantized modes only.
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

__all__ = ["OBJECTIVES", "scores", "summary_scores", "objective_label"]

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
        NaN without a quantizer), ``overflows`` (agent-instants), ``time``.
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
    overflows = np.array([int(np.count_nonzero(t.overflow)) for t in traces])
    peak = np.full(runs, np.nan)
    if traces[0].mode != "unquantized":
        xhat = np.stack([t.xhat for t in traces]).astype(np.float64)
        xt = np.stack([t.xtilde for t in traces]).astype(np.float64)
        theta = np.stack([t.theta for t in traces]).astype(np.float64)
        pred = xt[:, :-1] @ np.asarray(scenario.A, dtype=np.float64).T
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            chi = np.abs(xhat[:, 1:] - pred) / theta[:, :-1, None, None]
            peak = np.nanmax(np.where(np.isfinite(chi), chi, np.inf), axis=(1, 2, 3)) / ((2 * scenario.R + 1)
                                                                                         * scenario.sigma)
    logratio = np.log10(np.where(ratio > 0, ratio, 1e-300))
    if objective == "disagreement":
        primary, secondary = logratio, np.nan_to_num(peak, nan=0.0)
    elif objective == "saturation":
        primary, secondary = peak, overflows.astype(float)
    else:
        primary, secondary = time, logratio
    return primary, secondary, {"ratio": ratio, "peak": peak, "overflows": overflows, "time": time}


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
    return primary, overflows.astype(float), {"ratio": ratio, "peak": nan, "overflows": overflows, "time": nan}
