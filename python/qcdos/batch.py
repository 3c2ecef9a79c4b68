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

import numbers
import sys

import numpy as np

from ._batch_args import (as_list, check_batch_arguments, check_mask_rows, is_mask, is_mask_array, is_single_dos,
                          mask_runs, seed_array)
# check_verdict is importable from here too (qcdos.study uses it).
from ._summaries import (CONSENSUS_THRESHOLD, DIVERGENCE_RATIO, MEASURED_FIELDS, OUTCOMES, SUMMARY_FIELDS,  # noqa: F401
                         VERDICT_FIELDS, check_verdict, classify, summarize)
from ._util import dos_mask_and_intervals
from .errors import ConfigError
from .limits import MASK_BYTES_PER_INSTANT, check_memory, trace_bytes
from .loss import IidLoss, realise
from .scenario import Scenario
from .simulate import check_precision_once, scenario_arrays
from .trace import OPTIONAL_FIELDS, Trace, float_dtype, record_fields

__all__ = ["simulate_many", "simulate_runs", "summarize", "classify", "SUMMARY_FIELDS", "MEASURED_FIELDS", "VERDICT_FIELDS",
           "OUTCOMES", "CONSENSUS_THRESHOLD", "DIVERGENCE_RATIO"]

#: The name python/tests/test_batch.py tests mask_runs under.
_mask_runs = mask_runs

def _run_arrays(scenario, steps, dos, seeds, mode, link_loss, dt_, wire, storage, threads, threshold, divergence,
                allow_overflow, max_memory) -> dict:
    """simulate_runs after the common argument checks: validation once for the
    whole batch (vectorised), then one C++ call."""
    from . import _core

    check_precision_once(scenario, dt_)
    masks = None
    if is_mask_array(dos):
        masks = np.ascontiguousarray(dos)
        if masks.shape[0] == 0:
            raise ConfigError("dos", "expected at least one run")
        check_mask_rows(masks, steps)
        jammed, intervals = masks[0], np.zeros((0, 2))  # replaced per run in C++
    else:
        check_memory(MASK_BYTES_PER_INSTANT * (steps + 1), "steps", f"the DoS mask of {steps} instants", max_memory)
        try:
            jammed, intervals = dos_mask_and_intervals(dos, steps, scenario.delta_t)
        except ConfigError as exc:
            raise ConfigError("dos", f"run 0: {exc}") from exc
        if intervals is None:
            intervals = _core.mask_intervals(jammed, scenario.delta_t)
    seed_arr = seed_array(seeds)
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
    steps, mode, wire, storage, threads, threshold, divergence, allow_overflow, link_loss = check_batch_arguments(
        steps, mode, wire, storage, threads, threshold, divergence, allow_overflow, link_loss)
    if not (is_mask_array(dos) or is_single_dos(dos)):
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
    if is_mask_array(dos):
        dos_arg = [row for row in np.asarray(dos)]
        if not dos_arg:
            raise ConfigError("dos", "expected at least one run")
    else:
        dos_arg = dos
    seed_arr = seed_array(seeds)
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
    steps, mode, wire, storage, threads, threshold, divergence, allow_overflow, link_loss = check_batch_arguments(
        steps, mode, wire, storage, threads, threshold, divergence, allow_overflow, link_loss)
    dt_ = float_dtype(dtype)

    if summary and isinstance(scenarios, Scenario) and (is_mask_array(dos) or is_single_dos(dos)) \
            and link_loss == 0 and (progress is False or (progress is None and not sys.stderr.isatty())):
        # One scenario under one DoS or a 2-D mask array, and/or an array of
        # seeds: the whole batch goes to C++ as arrays (no per-run Python).
        res = _run_arrays(scenarios, steps, dos, seeds, mode, link_loss, dt_, wire, storage, threads, threshold,
                          divergence, allow_overflow, max_memory)
        from . import _core

        meta = res.pop("meta")
        common = dict({k: v for k, v in meta.items() if k not in _PER_RUN_META}, dtype=dt_.name, wire=wire)
        # One dict per run: the common keys, then the run's own (built in C++, one copy of `common` each).
        res["meta"] = _core.per_run_meta(common, *(meta[k] for k in _PER_RUN_META))
        return res

    scen_list = as_list(scenarios, lambda s: isinstance(s, Scenario))
    dos_list = as_list(dos, lambda d: d is None or is_mask(d) or hasattr(d, "jammed"))
    seed_list = as_list(seeds, lambda s: isinstance(s, numbers.Integral))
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

    mask_rows = row_runs = None
    if isinstance(dos, np.ndarray) and dos.ndim == 2 and dos.dtype == np.bool_:
        mask_rows = np.ascontiguousarray(dos)
        row_runs = mask_runs(mask_rows, steps)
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
        if got is None and row_runs is not None:  # a 2-D mask array: no schedule object per run
            k0, length = row_runs[r]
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
