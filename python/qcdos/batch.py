"""Batch simulation: many C++ runs on worker threads with the GIL released.

:func:`simulate_many` runs one scenario under many DoS schedules/masks or
seeds, or many scenarios, with the compiled simulator (``backend="cpp"``
only). Each run is one task of a work queue served by ``threads`` C++ worker
threads (``std::thread``), and each run calls the same
``qcdos::host::run_network`` as :func:`qcdos.simulate.simulate`, so a run's
trace is bit-identical to the one ``simulate`` returns.

:func:`simulate_runs` is the array API for studies: one scenario under a
(runs, steps + 1) boolean mask array and/or an array of seeds, validated once
for the whole batch and run in one C++ call, with every summary field returned
as one array.

With ``summary=True`` (default) no trace is kept: each worker runs into its
own scratch buffers, reused from run to run, that hold two rows of per-agent
data (instant 0 and the latest one) and per-instant scalars; the simulator
tallies what the summary needs from each instant before its row is reused.
When a run's full ``x``, ``z`` and overflow rows fit in 32 MiB the worker
keeps them for every instant (the observer states, decoded values and inputs
still cycle through two rows), so that lost float resolution and non-finite
states are found at the instant they happen; a larger run keeps only two
rows and per-instant tallies, and is then checked at k = 0 and k = steps only
(summary field ``every_instant`` False). Memory is therefore at most
``threads`` times max(32 MiB, 2 N agent rows + steps scalars), independent of
the number of runs.

Outcomes
--------
Each summary tells the failure modes apart (:func:`classify`, one field each):
``converged``, ``saturated`` (with ``overflow_count`` and ``overflow_first``),
``not_converged``, ``diverged``, ``resolution_lost`` (with
``resolution_lost_from``), plus one ``outcome`` label and the configurable
``consensus`` verdict. The disagreement ratio that decides them is taken at
the last instant whose disagreement the float type resolves
(``ratio_resolved``), not at the horizon, where it may be rounding noise.
"""

from __future__ import annotations

import collections.abc
import numbers
import sys

import numpy as np

from .limits import MASK_BYTES_PER_INSTANT
from .errors import ConfigError
from .limits import check_memory, trace_bytes
from .loss import IidLoss, realise
from .scenario import Scenario
from ._util import STORAGES, WIRES, check_choice, check_steps, check_threads, dos_mask_and_intervals
from .simulate import MODES, check_precision_once, scenario_arrays
from .trace import OPTIONAL_FIELDS, Trace, float_dtype, record_fields, sequential_mean

__all__ = ["simulate_many", "simulate_runs", "summarize", "classify", "SUMMARY_FIELDS", "MEASURED_FIELDS", "VERDICT_FIELDS",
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


def _disagreement_at(x: np.ndarray) -> float:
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
    outcome = np.where(diverged, "diverged", np.where(saturated, "saturated", np.where(
        converged, "converged", np.where(lost_final | (last < 0), "resolution_lost", "not_converged"))))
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
    d0 = _disagreement_at(trace.x[0])
    df = _disagreement_at(trace.x[-1])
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
        "disagreement_resolved": _disagreement_at(trace.x[last]) if last >= 0 else float("nan"),
        "nonfinite_from": int(nonfinite_at[0]) if nonfinite_at.size else -1,
        "every_instant": True,
    }
    measured.update(classify(measured, threshold, divergence, allow_overflow))
    return measured


def _check_batch_arguments(steps, mode, wire, storage, threads, threshold, divergence, allow_overflow, link_loss):
    """The argument checks :func:`simulate_runs` and :func:`simulate_many` share,
    in their order; returns the validated values in the order of the parameters."""
    steps = check_steps(steps)
    mode = check_choice("mode", mode, MODES)
    wire = check_choice("wire", wire, WIRES)
    storage = check_choice("storage", storage, STORAGES)
    threads = check_threads(threads)
    threshold, divergence, allow_overflow = check_verdict(threshold, divergence, allow_overflow)
    if isinstance(link_loss, bool) or not isinstance(link_loss, numbers.Real) or not 0.0 <= float(link_loss) <= 1.0:
        raise ConfigError("link_loss", f"expected a probability in [0, 1], got {link_loss!r}")
    link_loss = float(link_loss)
    if mode == "shared" and link_loss > 0:
        raise ConfigError("link_loss", "per-link loss needs mode='faithful'")
    if mode == "shared" and wire == "bytes":
        raise ConfigError("wire", "serialised packets exist only in mode='faithful'")
    return steps, mode, wire, storage, threads, threshold, divergence, allow_overflow, link_loss


def _mask_runs(masks: np.ndarray, steps: int) -> list:
    """For a 2-D boolean array (one mask per row): per row, the first jammed instant
    and the length in instants of every run of jammed instants, computed for all
    rows at once. ``k0 * delta_t`` and ``length * delta_t`` are then the intervals
    ``DosSchedule.from_steps(row, delta_t).intervals`` gives, bit for bit (the
    same products; from_steps' schedule keeps them as they are)."""
    if masks.shape[1] != steps + 1:
        raise ConfigError("dos", f"run 0: a boolean mask must have shape (steps+1,) = ({steps + 1},), "
                                 f"got rows of {masks.shape[1]}")
    bad = np.flatnonzero(masks[:, 0])
    if bad.size:
        raise ConfigError("dos", f"run {int(bad[0])}: mask[0] must be False: there is no transmission attempt "
                                 "at instant 0")
    padded = np.zeros((masks.shape[0], masks.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = masks
    edges = np.diff(padded, axis=1)
    rows_on, k0 = np.nonzero(edges == 1)
    _, k_end = np.nonzero(edges == -1)  # row-major: the same order of rows and runs as the starts
    cuts = np.searchsorted(rows_on, np.arange(1, masks.shape[0]))
    return list(zip(np.split(k0, cuts), np.split(k_end - k0, cuts)))


def _is_mask(obj) -> bool:
    if isinstance(obj, np.ndarray):
        return obj.ndim == 1 and obj.dtype != object  # an object array holds one schedule per run
    if isinstance(obj, (list, tuple)):
        return len(obj) > 0 and all(isinstance(b, (bool, np.bool_)) for b in obj)
    return False


def _as_list(value, is_single) -> list | None:
    """None if ``value`` is a single item, else the list of items: a list, tuple,
    range or other sequence, a 1-D array (seeds, an object array of schedules) or
    the rows of a 2-D array (one mask per row)."""
    if is_single(value):
        return None
    if isinstance(value, np.ndarray):
        return list(value) if value.ndim in (1, 2) else None
    if isinstance(value, collections.abc.Sequence) and not isinstance(value, (str, bytes)):
        return list(value)
    return None


def _is_mask_array(obj) -> bool:
    """A 2-D boolean array: one DoS mask per run (row)."""
    return isinstance(obj, np.ndarray) and obj.ndim == 2 and obj.dtype == np.bool_


def _is_single_dos(obj) -> bool:
    return obj is None or _is_mask(obj) or (hasattr(obj, "jammed") and hasattr(obj, "intervals"))


def _seed_array(seeds):
    """None for one seed (validated by the caller), else a uint64 array of the per-run seeds."""
    if isinstance(seeds, numbers.Integral) and not isinstance(seeds, bool):
        return None
    if isinstance(seeds, np.ndarray) and seeds.ndim == 1 and seeds.dtype.kind in "iu":
        if seeds.size and seeds.dtype.kind == "i" and int(seeds.min()) < 0:
            r = int(np.flatnonzero(seeds < 0)[0])
            raise ConfigError("seeds", f"run {r}: expected an integer in [0, 2^64), got {seeds[r]!r}")
        return np.ascontiguousarray(seeds, dtype=np.uint64)
    seq = _as_list(seeds, lambda s: isinstance(s, numbers.Integral))
    if seq is None:
        raise ConfigError("seeds", f"expected an integer or a sequence of integers, got {seeds!r}")
    for r, s in enumerate(seq):
        if isinstance(s, (bool, np.bool_)) or not isinstance(s, numbers.Integral) or not 0 <= s < 2**64:
            raise ConfigError("seeds", f"run {r}: expected an integer in [0, 2^64), got {s!r}")
    return np.array([int(s) for s in seq], dtype=np.uint64)


def _run_arrays(scenario, steps, dos, seeds, mode, link_loss, dt_, wire, storage, threads, threshold, divergence,
                allow_overflow, max_memory) -> dict:
    """simulate_runs after the common argument checks: validation once for the
    whole batch (vectorised), then one C++ call."""
    from . import _core

    check_precision_once(scenario, dt_)
    masks = None
    if _is_mask_array(dos):
        masks = np.ascontiguousarray(dos)
        if masks.shape[0] == 0:
            raise ConfigError("dos", "expected at least one run")
        if masks.shape[1] != steps + 1:
            raise ConfigError("dos", f"run 0: a boolean mask must have shape (steps+1,) = ({steps + 1},), "
                                     f"got rows of {masks.shape[1]}")
        bad = np.flatnonzero(masks[:, 0])
        if bad.size:
            raise ConfigError("dos", f"run {int(bad[0])}: mask[0] must be False: there is no transmission "
                                     "attempt at instant 0")
        jammed, intervals = masks[0], np.zeros((0, 2))  # replaced per run in C++
    else:
        check_memory(MASK_BYTES_PER_INSTANT * (steps + 1), "steps", f"the DoS mask of {steps} instants", max_memory)
        try:
            jammed, intervals = dos_mask_and_intervals(dos, steps, scenario.delta_t)
        except ConfigError as exc:
            raise ConfigError("dos", f"run 0: {exc}") from exc
        if intervals is None:
            intervals = _core.mask_intervals(jammed, scenario.delta_t)
    seed_arr = _seed_array(seeds)
    if seed_arr is None:
        if isinstance(seeds, bool) or not 0 <= seeds < 2**64:
            raise ConfigError("seeds", f"run 0: expected an integer in [0, 2^64), got {seeds!r}")
    if masks is not None and seed_arr is not None and seed_arr.size != masks.shape[0]:
        raise ConfigError("seeds", f"list-valued arguments must have the same length, got "
                                   f"{{'dos': {masks.shape[0]}, 'seeds': {seed_arr.size}}}")
    runs = masks.shape[0] if masks is not None else seed_arr.size if seed_arr is not None else 1
    if runs == 0:
        raise ConfigError("seeds", "expected at least one run")
    # The scenario's arrays as simulate converts them, once per scenario object.
    base = dict(scenario_arrays(scenario), delta_t=float(scenario.delta_t), steps=steps,
                jammed=np.ascontiguousarray(jammed, dtype=bool),
                intervals=np.ascontiguousarray(intervals, dtype=np.float64),
                seed=0 if seed_arr is not None else int(seeds))
    out = _core.simulate_batch_masks(base, masks, seed_arr, runs, mode=mode, link_loss=link_loss,
                                     wire_bytes=(wire == "bytes"), dtype=dt_.name,
                                     force_dynamic=(storage == "dynamic"), threads=int(threads),
                                     threshold=float(threshold))
    result = {k: out["summary"][k] for k in MEASURED_FIELDS}
    result.update(classify(result, threshold, divergence, allow_overflow))
    result["meta"] = out["meta"]
    return result


def simulate_runs(scenario: Scenario, steps: int, dos=None, *, seeds=0, mode: str = "faithful",
                  link_loss: float = 0.0, dtype=np.float64, wire: str = "indices", storage: str = "auto",
                  threads: int | None = None, threshold: float = CONSENSUS_THRESHOLD,
                  divergence: float = DIVERGENCE_RATIO, allow_overflow: bool = True, max_memory=None) -> dict:
    """Summaries of many runs of one scenario: DoS masks and/or seeds as arrays in, arrays out.

    The batch API for studies: every argument is checked once for the whole
    batch (the masks with vectorised tests), each run's DoS timeline is
    derived from its mask row in C++, and the runs are split across
    ``threads`` C++ workers, each reusing its buffers from run to run. Every
    value equals ``summarize(simulate(...))`` of the same run, bit for bit.

    Parameters
    ----------
    scenario : Scenario
    steps : int
        Instants after k = 0.
    dos : 2-D array of bool, DosSchedule, 1-D boolean mask or None
        A (runs, steps + 1) boolean array, one mask per run (``mask[:, 0]``
        False), or one DoS for every run.
    seeds : int or 1-D array_like of int
        Per-link loss seed(s) in [0, 2^64): one for every run, or one per run.
    mode, link_loss, dtype, wire, storage, threads, threshold, divergence, allow_overflow, max_memory
        As in :func:`simulate_many`.

    Returns
    -------
    dict
        One array per run for every key of :data:`SUMMARY_FIELDS`, and
        ``"meta"``: a dict with the simulator meta common to every run
        (``kernel``, ``simd``, ``threads``, ...) and arrays ``dos_events``,
        ``zoom_guard`` (-1: never), ``rejected_packets``,
        ``theta_mismatches``.

    Raises
    ------
    ConfigError
        Naming the argument, as :func:`simulate_many`.
    """
    if not isinstance(scenario, Scenario):
        raise ConfigError("scenario", f"expected a Scenario, got {type(scenario).__name__}")
    steps, mode, wire, storage, threads, threshold, divergence, allow_overflow, link_loss = _check_batch_arguments(
        steps, mode, wire, storage, threads, threshold, divergence, allow_overflow, link_loss)
    if not (_is_mask_array(dos) or _is_single_dos(dos)):
        raise ConfigError("dos", "expected a 2-D boolean array (one mask per run), a DosSchedule, a boolean "
                                 f"mask or None, got {type(dos).__name__}")
    dt_ = float_dtype(dtype)
    if link_loss > 0:
        return _runs_with_loss(scenario, steps, dos, seeds, mode, link_loss, dt_, wire, storage, threads,
                               threshold, divergence, allow_overflow, max_memory)
    res = _run_arrays(scenario, steps, dos, seeds, mode, link_loss, dt_, wire, storage, threads, threshold,
                      divergence, allow_overflow, max_memory)
    res["meta"].update(dtype=dt_.name, wire=wire)
    return res


_PER_RUN_META = ("dos_events", "zoom_guard", "rejected_packets", "theta_mismatches")


def _runs_with_loss(scenario, steps, dos, seeds, mode, link_loss, dt_, wire, storage, threads, threshold,
                    divergence, allow_overflow, max_memory) -> dict:
    """simulate_runs with per-link loss: every run has its own drop list
    (realised in Python from its seed), so the runs go through simulate_many's
    per-run path; the result is put in simulate_runs' array form."""
    if _is_mask_array(dos):
        dos_arg = [row for row in np.asarray(dos)]
        if not dos_arg:
            raise ConfigError("dos", "expected at least one run")
    else:
        dos_arg = dos
    seed_arr = _seed_array(seeds)
    seeds_arg = seeds if seed_arr is None else [int(v) for v in seed_arr]
    # simulate_many broadcasts a single DoS or seed over the other's list.
    res = simulate_many(scenario, dos_arg, steps, seeds=seeds_arg, mode=mode, link_loss=link_loss,
                        dtype=dt_.type, wire=wire, storage=storage, summary=True, threads=threads,
                        threshold=threshold, progress=False, divergence=divergence, allow_overflow=allow_overflow,
                        max_memory=max_memory)
    metas = res.pop("meta")
    common = {k: v for k, v in metas[0].items() if k not in _PER_RUN_META}
    for k in _PER_RUN_META:
        values = [m.get(k) for m in metas]
        if k == "zoom_guard":
            values = [-1 if v is None else v for v in values]
        common[k] = np.asarray(values, dtype=np.int64)
    res["meta"] = common
    return res


def simulate_many(scenarios, dos=None, steps: int = 0, *, seeds=0, mode: str = "faithful",
                  link_loss: float = 0.0, dtype=np.float64, wire: str = "indices", storage: str = "auto",
                  summary: bool = True, threads: int | None = None,
                  threshold: float = CONSENSUS_THRESHOLD, progress: bool | None = None, record="all",
                  divergence: float = DIVERGENCE_RATIO, allow_overflow: bool = True, max_memory=None):
    """Run many simulations in C++, in parallel, and return summaries or traces.

    Parameters
    ----------
    scenarios : Scenario or sequence of Scenario
        One scenario (shared by every run) or one per run.
    dos : DosSchedule, boolean mask, None, or a sequence of these
        One attacker for every run, or one per run (a list, tuple or 1-D object
        array of schedules/masks/None, or a 2-D boolean array with one mask per
        row; a 1-D boolean array is one mask).
    steps : int
        Instants after k = 0 (the same for every run).
    seeds : int or sequence of int
        Per-link loss seed(s), as in :func:`qcdos.simulate.simulate`: one for
        every run, or one per run (a list, tuple, range or 1-D integer array).
    mode, link_loss, dtype, wire, storage
        As in :func:`qcdos.simulate.simulate`, common to every run.
    summary : bool
        True: return a dict of NumPy arrays, one entry per run, with the keys
        of :data:`SUMMARY_FIELDS` (see :func:`summarize`; the values equal
        ``summarize(simulate(...))`` exactly) plus ``"meta"``, a list of the
        per-run simulator meta dicts. False: return a list of
        :class:`~qcdos.trace.Trace`, equal to what ``simulate`` returns.
    threads : int or None
        Worker threads, at most 1024 (default: every CPU the process may run
        on, ``qcdos.simulate.available_cpus()``; never more than the runs).
    threshold, divergence, allow_overflow
        The verdict of the summaries, see :func:`classify` (defaults 1e-2,
        1.0, True).
    record : "all" or collection of str
        With ``summary=False``: the optional per-agent arrays each trace keeps,
        as in :func:`qcdos.simulate.simulate`. Summaries need none of them,
        so with ``summary=True`` it must stay ``"all"``.
    progress : bool or None
        Show a tqdm progress bar over completed runs. ``None`` (default): only
        when stderr is a terminal and there are more runs than threads. The
        runs are then handed to C++ in chunks (results are the same).
    max_memory : int, float or None
        Bytes the DoS masks and (``summary=False``) the traces of all runs may
        take; None: ``QCDOS_MAX_MEMORY`` or 4 GiB (:mod:`qcdos.limits`).

    The number of runs is the common length of the list-valued arguments among
    ``scenarios``, ``dos`` and ``seeds``; single values are broadcast. One
    scenario with a 2-D mask array or a single DoS (any ``seeds``), summaries
    and no progress bar take the array path of :func:`simulate_runs` (the
    whole batch in one C++ call); the results are the same.

    Raises
    ------
    ConfigError
        Naming the argument: ``scenarios``, ``dos``, ``steps``, ``seeds``,
        ``mode``, ``link_loss``, ``dtype``, ``wire``, ``storage``, ``summary``,
        ``threads``, ``threshold``, ``divergence``, ``allow_overflow``, ``record``; ``steps`` also when
        the runs would exceed the memory limit.
    """
    if not isinstance(summary, (bool, np.bool_)):
        raise ConfigError("summary", f"expected True or False, got {summary!r}")
    record = record_fields(record)
    if summary and record != OPTIONAL_FIELDS:
        raise ConfigError("record", "summaries keep no per-agent arrays; record applies with summary=False")
    steps, mode, wire, storage, threads, threshold, divergence, allow_overflow, link_loss = _check_batch_arguments(
        steps, mode, wire, storage, threads, threshold, divergence, allow_overflow, link_loss)
    dt_ = float_dtype(dtype)

    if summary and isinstance(scenarios, Scenario) and (_is_mask_array(dos) or _is_single_dos(dos)) \
            and link_loss == 0 and (progress is False or (progress is None and not sys.stderr.isatty())):
        # One scenario under one DoS or a 2-D mask array, and/or an array of
        # seeds: the whole batch goes to C++ as arrays (no per-run Python).
        res = _run_arrays(scenarios, steps, dos, seeds, mode, link_loss, dt_, wire, storage, threads, threshold,
                          divergence, allow_overflow, max_memory)
        meta = res.pop("meta")
        per_run = ("dos_events", "zoom_guard", "rejected_packets", "theta_mismatches")
        common = dict({k: v for k, v in meta.items() if k not in per_run}, dtype=dt_.name, wire=wire)
        cols = [meta[k].tolist() for k in per_run]
        res["meta"] = [dict(common, dos_events=e, zoom_guard=None if g < 0 else g, rejected_packets=rp,
                            theta_mismatches=tm) for e, g, rp, tm in zip(*cols)]
        return res

    scen_list = _as_list(scenarios, lambda s: isinstance(s, Scenario))
    dos_list = _as_list(dos, lambda d: d is None or _is_mask(d) or hasattr(d, "jammed"))
    seed_list = _as_list(seeds, lambda s: isinstance(s, numbers.Integral))
    lengths = {name: len(v) for name, v in (("scenarios", scen_list), ("dos", dos_list), ("seeds", seed_list))
               if v is not None}
    if len(set(lengths.values())) > 1:
        raise ConfigError(next(iter(sorted(lengths)[1:])),
                          f"list-valued arguments must have the same length, got {lengths}")
    runs = next(iter(lengths.values())) if lengths else 1
    if runs == 0:
        raise ConfigError(next(iter(lengths)), "expected at least one run")
    scen_list = scen_list if scen_list is not None else [scenarios] * runs
    dos_list = dos_list if dos_list is not None else [dos] * runs
    seed_list = seed_list if seed_list is not None else [seeds] * runs
    for r, s in enumerate(scen_list):
        if not isinstance(s, Scenario):
            raise ConfigError("scenarios", f"run {r}: expected a Scenario, got {type(s).__name__}")
    for s in {id(s): s for s in scen_list}.values():  # once per distinct scenario
        s.check_precision(dt_)
    for r, s in enumerate(seed_list):
        if isinstance(s, bool) or not isinstance(s, numbers.Integral) or not 0 <= s < 2**64:
            raise ConfigError("seeds", f"run {r}: expected an integer in [0, 2^64), got {s!r}")
    # Before any mask or trace exists: with summary=False every run's trace is
    # kept; either way each distinct DoS becomes a mask of steps+1 instants.
    if progress is None:
        progress = sys.stderr.isatty() and runs > threads
    masks = len({id(d) for d in dos_list}) * MASK_BYTES_PER_INSTANT * (steps + 1)
    traces = 0 if summary else sum(trace_bytes(s.N, s.n, s.w, steps, dt_.itemsize, record) for s in scen_list)
    check_memory(masks + traces, "steps", f"{runs} run(s) of {steps} instants"
                 + ("" if summary else " keeping their traces"), max_memory)

    from . import _core

    mask_rows = mask_runs = None
    if isinstance(dos, np.ndarray) and dos.ndim == 2 and dos.dtype == np.bool_:
        mask_rows = np.ascontiguousarray(dos)
        mask_runs = _mask_runs(mask_rows, steps)
    # Scenario arrays are converted once per distinct scenario object.
    cache: dict[int, dict] = {}
    dos_cache: dict[int, tuple] = {}
    tasks = []
    for r in range(runs):
        sc = scen_list[r]
        base = cache.get(id(sc))
        if base is None:
            indptr, indices, weights = sc.adjacency_lists()
            base = dict(
                A=np.ascontiguousarray(sc.A, dtype=np.float64), B=np.ascontiguousarray(sc.B, dtype=np.float64),
                C=np.ascontiguousarray(sc.C, dtype=np.float64),
                F=None if sc.F is None else np.ascontiguousarray(sc.F, dtype=np.float64),
                K=np.ascontiguousarray(sc.K, dtype=np.float64), gamma1=float(sc.gamma1), gamma2=float(sc.gamma2),
                theta0=float(sc.theta0), sigma=float(sc.sigma), R=int(sc.R),
                indptr=np.ascontiguousarray(indptr, dtype=np.int64),
                indices=np.ascontiguousarray(indices, dtype=np.int64),
                weights=np.ascontiguousarray(weights, dtype=np.float64),
                x0=np.ascontiguousarray(sc.x0, dtype=np.float64), delta_t=float(sc.delta_t))
            cache[id(sc)] = base
        d = dos_list[r]
        key = (id(d), base["delta_t"])
        got = dos_cache.get(key)
        if got is None and mask_runs is not None:  # a 2-D mask array: no schedule object per run
            k0, length = mask_runs[r]
            got = (mask_rows[r], np.ascontiguousarray(np.column_stack((k0 * base["delta_t"],
                                                                        length * base["delta_t"]))))
        elif got is None:
            try:
                mask, intervals = dos_mask_and_intervals(d, steps, base["delta_t"])
            except ConfigError as exc:
                raise ConfigError("dos", f"run {r}: {exc}") from exc
            if intervals is None:
                intervals = _core.mask_intervals(mask, base["delta_t"])
            got = (np.ascontiguousarray(mask, dtype=bool), np.ascontiguousarray(intervals, dtype=np.float64))
            dos_cache[key] = got
        task = dict(base, steps=steps, jammed=got[0], intervals=got[1], seed=int(seed_list[r]))
        if link_loss > 0:
            # The loss is realised in Python, as qcdos.simulate does (the same
            # drops for the same scenario, steps and seed): the compiled
            # simulator consumes an explicit drop list.
            task["drops"] = realise(IidLoss(link_loss), sc, steps, int(seed_list[r]), name="link_loss")
        tasks.append(task)

    def run(chunk):
        return _core.simulate_batch(chunk, mode=mode, link_loss=0.0, wire_bytes=(wire == "bytes"),
                                    dtype=dt_.name, force_dynamic=(storage == "dynamic"), summary=bool(summary),
                                    threads=int(threads), threshold=float(threshold), record=record)

    if progress:
        from tqdm import tqdm

        # Chunks of several runs per thread keep both cores busy between updates.
        size = max(4 * int(threads), -(-len(tasks) // 50))
        parts = []
        with tqdm(total=len(tasks), desc="simulate_many", unit="run", leave=False) as bar:
            for lo in range(0, len(tasks), size):
                parts.append(run(tasks[lo:lo + size]))
                bar.update(min(size, len(tasks) - lo))
        out = {"meta": [m for p in parts for m in p["meta"]]}
        if summary:
            out["summary"] = {k: np.concatenate([np.asarray(p["summary"][k]) for p in parts])
                              for k in parts[0]["summary"]}
        else:
            out["traces"] = [t for p in parts for t in p["traces"]]
    else:
        out = run(tasks)
    metas = [dict(m, dtype=dt_.name, wire=wire) for m in out["meta"]]
    if summary:
        result = {k: np.asarray(out["summary"][k]) for k in MEASURED_FIELDS}
        result.update(classify(result, threshold, divergence, allow_overflow))
        result["meta"] = metas
        return result
    traces = []
    for r, arrays in enumerate(out["traces"]):
        traces.append(Trace(**dict(arrays), delta_t=tasks[r]["delta_t"], backend="cpp", mode=mode, meta=metas[r]))
    return traces
