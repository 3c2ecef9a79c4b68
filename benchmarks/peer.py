"""qcdos against the loop a user would write instead: numba (benchmarks/numba_shared.py).

    python benchmarks/peer.py [--quick] [--repeats R] [--json out.json]

For each case the numba peer's result is first checked bit for bit against
qcdos (x, z, theta and the overflow flags of one run; every summary field of
a batch), then both are timed in the same process, interleaved (qcdos, numba,
qcdos, numba, ...), and the medians and ranges are reported with the ratio
qcdos time / numba time (below 1: qcdos is faster). The target of the
performance issue is a ratio <= 0.5 on every row: one qcdos thread against
serial numba, and all threads against ``prange`` numba.

Needs the ``bench`` extra (numba). Also called by ``benchmarks/run.py``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from run import oscillator  # noqa: E402  (the benchmark network, shared with run.py)

#: Target: qcdos at least twice as fast as numba on every row.
TARGET_RATIO = 0.5


def _mask(steps):
    m = np.zeros(steps + 1, bool)
    m[5::5] = True  # every fifth instant jammed, as in run.py
    return m


#: Variants that run on the calling thread only: timed by that thread's CPU time
#: (time.thread_time), which a busy shared machine does not inflate by
#: descheduling the process; the multi-threaded variants are timed by the wall clock.
SERIAL = ("qcdos_1thread", "numba_serial")


def _interleaved(fns, repeats):
    """Times of each function, taking turns within every repeat: thread CPU time
    for the :data:`SERIAL` variants, wall time for the others (both are kept in
    ``wall`` / ``cpu``)."""
    wall = {name: [] for name in fns}
    cpu = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t, c = time.perf_counter(), time.thread_time()
            result = fn()
            cpu[name].append(time.thread_time() - c)
            wall[name].append(time.perf_counter() - t)
            del result
    times = {name: (cpu[name] if name in SERIAL else wall[name]) for name in fns}
    return times, wall


def _stats(ts, per):
    return {"median": statistics.median(ts) / per, "min": min(ts) / per, "max": max(ts) / per}


def _check_run(sc, mask, steps):
    import numba_shared as peer
    import qcdos

    tr = qcdos.simulate(sc, mask, steps, mode="shared")
    problem = peer.prepare(sc)
    variants = {"serial": lambda: peer.run(problem, mask), "prange": lambda: peer.run_parallel(problem, mask, min_agents=1)}
    for label, fn in variants.items():
        r = fn()
        for name in ("x", "z", "theta", "overflow"):
            if not _same_bytes(r[name], getattr(tr, name)):
                raise AssertionError(f"numba peer ({label}) differs from qcdos in {name} on {sc.name}")


def _same_bytes(a, b):
    """Equal dtype, shape and bytes: NaN payloads and signed zeros included."""
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _diverging(sc):
    """The scenario with A scaled by 30: its runs overflow and reach inf and NaN
    within 300 instants, so that the checks reach the quantizer's non-finite
    inputs (an earlier peer returned index 1 instead of R for a NaN, and the
    checks on converging runs never saw it)."""
    return dataclasses.replace(sc, A=np.asarray(sc.A) * 30.0)


def single_run_case(label, sc, steps, repeats, record):
    """One run: qcdos shared (1 thread / all threads) against numba (serial / prange)."""
    import numba_shared as peer
    import qcdos

    mask = _mask(steps)
    record_all = record == "all"  # x-only runs: neither side keeps z
    check_steps = min(steps, 50)
    _check_run(sc, mask[:check_steps + 1], check_steps)
    if sc.N <= 16:  # small: also a run that overflows and goes to inf / NaN
        _check_run(_diverging(sc), _mask(300), 300)
    problem = peer.prepare(sc)  # converted once, as a user would: the timed calls run the kernel only
    fns = {
        "qcdos_1thread": lambda: qcdos.simulate(sc, mask, steps, mode="shared", threads=1, record=record),
        "numba_serial": lambda: peer.run(problem, mask, record_all),
        "qcdos_threads": lambda: qcdos.simulate(sc, mask, steps, mode="shared", record=record),
        "numba_prange": lambda: peer.run_parallel(problem, mask, record_all),
    }
    per = sc.N * steps * 1e-9  # ns per agent-instant
    times, wall = _interleaved(fns, repeats)
    row = {"case": label, "unit": "ns/agent-instant", **{k: _stats(v, per) for k, v in times.items()},
           "wall": {k: _stats(v, per) for k, v in wall.items()}}
    row["ratio_serial"] = row["qcdos_1thread"]["median"] / row["numba_serial"]["median"]
    row["ratio_parallel"] = row["qcdos_threads"]["median"] / row["numba_prange"]["median"]
    return row


def batch_case(label, repeats, runs=1000):
    """simulate_many of the paper's general example against numba's batch loop."""
    import numba_shared as peer
    import qcdos

    ex = qcdos.examples.paper_general()
    steps = ex.steps
    draws = [qcdos.random_schedule(10.0, 15, 1.9, seed, delta_t=ex.scenario.delta_t) for seed in range(runs)]
    masks = np.array([d.jammed(steps, ex.scenario.delta_t) for d in draws])
    ref = qcdos.simulate_many(ex.scenario, list(masks), steps, mode="shared")  # the per-run path, as reference
    fast = qcdos.simulate_many(ex.scenario, masks, steps, mode="shared")  # the array path that is timed
    for name in qcdos.batch.SUMMARY_FIELDS:
        if not np.array_equal(np.asarray(fast[name]), np.asarray(ref[name])):
            raise AssertionError(f"simulate_many with a 2-D mask array differs from the per-run path in {name}")
    problem = peer.prepare(ex.scenario)
    for parallel in (False, True):
        got = peer.run_batch(problem, masks, parallel=parallel)
        for name in peer.BATCH_FIELDS:
            if not np.array_equal(got[name], np.asarray(ref[name])):
                raise AssertionError(f"numba batch (parallel={parallel}) differs from simulate_many in {name}")
    wild = _diverging(ex.scenario)  # runs that overflow and go to inf / NaN
    wild_masks = np.random.default_rng(5).random((8, 302)) < 0.3
    wild_masks[:, 0] = False
    wild_ref = qcdos.simulate_many(wild, wild_masks, 301, mode="shared")
    for parallel in (False, True):
        got = peer.run_batch(peer.prepare(wild), wild_masks, parallel=parallel)
        for name in peer.BATCH_FIELDS:
            if not _same_bytes(got[name], np.asarray(wild_ref[name])):
                raise AssertionError(f"numba batch (parallel={parallel}) differs from simulate_many in {name} "
                                     "on diverging runs")
    fns = {
        "qcdos_1thread": lambda: qcdos.simulate_many(ex.scenario, masks, steps, mode="shared", threads=1),
        "numba_serial": lambda: peer.run_batch(problem, masks),
        "qcdos_threads": lambda: qcdos.simulate_many(ex.scenario, masks, steps, mode="shared"),
        "numba_prange": lambda: peer.run_batch(problem, masks, parallel=True),
    }
    times, wall = _interleaved(fns, repeats)
    row = {"case": label, "unit": "runs/s", "wall": {k: {"median": runs / statistics.median(v)} for k, v in wall.items()}}
    for k, v in times.items():
        row[k] = {"median": runs / statistics.median(v), "min": runs / max(v), "max": runs / min(v)}
    # Ratio of times (qcdos / numba), as for the other rows.
    row["ratio_serial"] = row["numba_serial"]["median"] / row["qcdos_1thread"]["median"]
    row["ratio_parallel"] = row["numba_prange"]["median"] / row["qcdos_threads"]["median"]
    return row


def cases(quick=False):
    """(label, callable(repeats)) of every row of the performance issue's table."""
    big = [(10**4, 200), (10**5, 100), (10**6, 20)]
    if quick:
        big = [(10**4, 50), (10**5, 10)]
    out = [("N = 4, 2000 instants", lambda r: single_run_case(
        "N = 4, 2000 instants", __import__("qcdos").examples.paper_general().scenario, 2000, r, "all"))]
    K = None
    for N, steps in big:
        if N <= 10**4:
            sc = oscillator(N)
            K = sc.K
        label = f"N = {N:.0e}, {steps} instants, record=('x',)".replace("e+0", "e")
        out.append((label, lambda r, N=N, steps=steps, label=label, K=K: single_run_case(
            label, oscillator(N, K=K if N > 10**4 else None), steps, r, ("x",))))
    out.append(("1000 runs of paper_general, simulate_many(2-D mask array)", lambda r: batch_case(
        "1000 runs of paper_general, simulate_many(2-D mask array)", r)))
    return out


NOTE = ("ratio = qcdos time / numba time (<= 0.5 is the target: qcdos at least 2x faster); medians, (min-max) over "
        "interleaved repeats; 1-thread/serial columns in thread CPU time, threads/prange columns in wall time; "
        "every numba result checked bit for bit first")


def table(rows):
    lines = ["| case | qcdos 1 thread | numba serial | ratio | qcdos threads | numba prange | ratio | target |",
             "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        def cell(name):
            s = row[name]
            return f"{s['median']:.4g} ({s['min']:.3g}-{s['max']:.3g})"
        met = row["ratio_serial"] <= TARGET_RATIO and row["ratio_parallel"] <= TARGET_RATIO
        lines.append(f"| {row['case']} [{row['unit']}] | {cell('qcdos_1thread')} | {cell('numba_serial')} | "
                     f"{row['ratio_serial']:.2f} | {cell('qcdos_threads')} | {cell('numba_prange')} | "
                     f"{row['ratio_parallel']:.2f} | {'met' if met else 'MISSED'} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="smaller sizes (a smoke run)")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    rows = []
    for label, fn in cases(args.quick):
        print(f"... {label}", file=sys.stderr, flush=True)
        rows.append(fn(args.repeats))
    print(NOTE)
    print(table(rows))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return rows


if __name__ == "__main__":
    main()
