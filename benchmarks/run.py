"""qcdos benchmark suite (not part of the test suite).

    python benchmarks/run.py [--quick] [--json out.json]

With numba installed (``pip install ".[bench]"``) it also times qcdos against
an independent numba implementation of shared mode (benchmarks/peer.py).
    python benchmarks/run.py --instructions-only   # the six simulator counts only

Measures, in one run: wall time of the C++ simulator (faithful, shared) and the
NumPy reference on three cases; instructions per agent-instant (callgrind) of
the firmware Agent step, of the simulator loop and of a hand-written faithful
loop without the firmware (faithful_floor.cpp); heap allocations inside the
instant loop; memory per agent. Prints a table with met/missed per target and
writes JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD = os.path.join(ROOT, "build", "bench")
FLAGS = ["-std=c++17", "-O2", "-ffp-contract=off", "-DNDEBUG", "-I", os.path.join(ROOT, "cpp/include"),
         "-I", os.path.join(ROOT, "cpp/src/include"), "-I", "/usr/include/eigen3"]


def best_of(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
        del result  # free the trace before the next run (fair to the next backend too)
    return min(times)


def oscillator(N, seed=1, K=None):
    """The benchmark network: N rotating oscillators on a random 4-regular graph.

    ``K`` given: used as it is (benchmarks/peer.py passes the gain designed at
    10^4 agents to larger graphs of the same kind, where designing it would
    cost more than the run); else designed for this graph.
    """
    import networkx as nx
    import qcdos
    from qcdos import design

    h = 0.1
    A = np.array([[np.cos(h), np.sin(h)], [-np.sin(h), np.cos(h)]])
    B = h * np.eye(2)
    C = np.array([[1.0, 0.0]])
    G = nx.random_regular_graph(4, N, seed=seed)
    L = nx.laplacian_matrix(G, nodelist=range(N)).astype(float).tocsr()
    if K is None:
        K = design.consensus_gain(A, B, L)
    F = design.observer_gain(A, C, 0.5)
    x0 = np.random.default_rng(seed).uniform(-1, 1, (N, 2))
    # gamma1 = 0.97 > rho(J) = 0.866: theta(1000) = 2 * 0.97^1000 ~ 1e-13 stays above
    # the double resolution of the (non-decaying, rho(A) = 1) common mode, so the
    # 1000-instant case measures the nominal regime, not saturated encoders.
    return qcdos.Scenario(A=A, B=B, C=C, K=K, F=F, laplacian=L, x0=x0, gamma1=0.97, gamma2=1.5, theta0=2.0,
                          sigma=0.5, R=20, delta_t=0.1, name=f"oscillator{N}")


def wall_times(sc, dos, steps, repeats, with_ref=True, record="all"):
    """Best-of-`repeats` wall times of simulate() per backend/mode; `record` as
    in simulate (the same for every backend, so that they return the same arrays).

    The backends take turns within every repeat (faithful, shared, shared on one
    thread, reference, then again), so that a slow phase of this shared machine
    falls on all of them instead of on whichever was being timed at that moment.
    """
    from qcdos.simulate import simulate

    runs = {
        "faithful": lambda: simulate(sc, dos, steps, mode="faithful", record=record),  # threads: every CPU
        "shared": lambda: simulate(sc, dos, steps, mode="shared", record=record),
        "shared_1thread": lambda: simulate(sc, dos, steps, mode="shared", threads=1, record=record),
    }
    if with_ref:
        runs["reference"] = lambda: simulate(sc, dos, steps, backend="reference", record=record)
    times = {name: [] for name in runs}
    for _ in range(repeats):
        for name, fn in runs.items():
            times[name].append(best_of(fn, 1))
    out = {"record": record, **{name: min(t) for name, t in times.items()}}
    out["all_times"] = times
    for mode in ("faithful", "shared"):
        out[f"{mode}_threads"] = simulate(sc, None, 1, mode=mode).meta["threads"]
    return out


def fixed_overhead(blocks=7, calls=300):
    """Median over blocks of the mean time of one simulate() call of the paper's
    general example (N = 4) for one instant, shared mode, in seconds: the
    per-call cost with (almost) no simulation in it. Thread CPU time (the call
    runs on this thread), so that a busy shared machine does not inflate it."""
    import statistics

    from qcdos import examples
    from qcdos.simulate import simulate

    sc = examples.paper_general().scenario
    for _ in range(50):
        simulate(sc, None, 1, mode="shared")
    per = []
    for _ in range(blocks):
        t = time.thread_time()
        for _ in range(calls):
            simulate(sc, None, 1, mode="shared")
        per.append((time.thread_time() - t) / calls)
    return {"median": statistics.median(per), "min": min(per), "max": max(per)}


def batch_rate(runs=1000, repeats=5):
    """Runs per second of simulate_many on the paper's general example (N = 4, 100
    instants, shared mode, one random DoS mask per run as a 2-D array, every CPU):
    median, min, max over repeats."""
    import statistics

    import qcdos

    ex = qcdos.examples.paper_general()
    masks = np.array([qcdos.random_schedule(10.0, 15, 1.9, seed, delta_t=ex.scenario.delta_t)
                      .jammed(ex.steps, ex.scenario.delta_t) for seed in range(runs)])
    qcdos.simulate_many(ex.scenario, masks, ex.steps, mode="shared")
    rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        qcdos.simulate_many(ex.scenario, masks, ex.steps, mode="shared")
        rates.append(runs / (time.perf_counter() - t))
    return {"median": statistics.median(rates), "min": min(rates), "max": max(rates)}


def setup_cost(sc, repeats=3):
    """ns per agent of a 1-instant shared run, one thread, x only (setup + one instant)."""
    from qcdos.simulate import simulate

    t = min(best_of(lambda: simulate(sc, None, 1, mode="shared", threads=1, record=("x",)), 1) for _ in range(repeats))
    return t / sc.N * 1e9


def simulator_sources():
    """Every .cpp of the host simulator library (cpp/src) except the batch runner."""
    src_dir = os.path.join(ROOT, "cpp/src")
    return sorted(os.path.join(src_dir, f) for f in os.listdir(src_dir) if f.endswith(".cpp") and f != "batch.cpp")


def compile_tools(sim_loop_only=False):
    os.makedirs(BUILD, exist_ok=True)
    src = simulator_sources()
    subprocess.run(["g++", *FLAGS, os.path.join(ROOT, "benchmarks/sim_loop.cpp"), *src, "-o",
                    os.path.join(BUILD, "sim_loop")], check=True)
    if sim_loop_only:
        return
    subprocess.run(["g++", *FLAGS, os.path.join(ROOT, "benchmarks/agent_step.cpp"), "-o",
                    os.path.join(BUILD, "agent_step")], check=True)
    subprocess.run(["g++", *FLAGS, os.path.join(ROOT, "benchmarks/first_touch.cpp"), *src, "-o",
                    os.path.join(BUILD, "first_touch"), "-pthread"], check=True)
    floor = os.path.join(ROOT, "benchmarks/faithful_floor.cpp")
    subprocess.run(["g++", *FLAGS, floor, *src, "-o", os.path.join(BUILD, "faithful_floor"), "-pthread"], check=True)
    if has_avx2():  # the same source with VEX (three-operand) encodings, no other change
        subprocess.run(["g++", *FLAGS, "-mavx2", floor, *src, "-o", os.path.join(BUILD, "faithful_floor_avx2"),
                        "-pthread"], check=True)


def has_avx2():
    try:
        with open("/proc/cpuinfo") as f:
            return any(line.startswith("flags") and " avx2" in line for line in f)
    except OSError:
        return False


def first_touch(N, steps, threads, record="all"):
    """Kernel wall time into fresh vs pre-touched output buffers (best of 3), and
    of state_moments (the per-instant max/min/mean Trace.resolution_lost needs)."""
    res = {}
    for pretouch, key in ((0, "fresh"), (1, "pretouched")):
        r = subprocess.run([os.path.join(BUILD, "first_touch"), str(N), str(steps), str(threads), str(pretouch), record],
                           capture_output=True, text=True, check=True)
        res[key] = float(re.search(r" seconds=([0-9.]+)", r.stdout).group(1))
        res["threads"] = int(re.search(r"threads=(\d+)", r.stdout).group(1))
        res["moments"] = min(res.get("moments", 1e300), float(re.search(r"moments_seconds=([0-9.]+)", r.stdout).group(1)))
    return res


def trace_first_touch(N, steps, repeats=3):
    """Allocating the NumPy arrays of a full trace (n = w = 2) and writing one
    byte per 4 KiB page: the memory cost any backend pays to return a fresh trace."""
    def touch():
        S = steps + 1
        arrays = [np.empty((S, N, 2)) for _ in range(4)] + [np.empty((S, N, 2), np.int32), np.empty((S, N), bool)]
        for a in arrays:
            a.reshape(-1).view(np.uint8)[::4096] = 1
        return arrays
    return best_of(touch, repeats)


def callgrind_ir(exe, *args, env=None):
    out = os.path.join(BUILD, "cg.out")
    r = subprocess.run(["valgrind", "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={out}",
                        os.path.join(BUILD, exe), *map(str, args)], capture_output=True, text=True, check=True,
                       env=env)
    m = re.search(r"Collected\s*:\s*(\d+)", r.stderr)
    return int(m.group(1))


def instructions(N, s1, s2, dos=True, sim_loop_only=False):
    """Instructions per agent-instant on the ring problem (benchmarks/ring_problem.hpp):
    every fifth instant jammed (dos=True) or none (jammed instants skip the
    deliveries and the control, so no DoS is the costlier case). sim_loop_only:
    the simulator's three counts (faithful, shared, shared SSE2 copy) only."""
    extra = () if dos else ("nodos",)
    runs = [("sim_faithful", "sim_loop", ("faithful", *extra)), ("sim_shared", "sim_loop", ("shared", *extra))]
    if dos and not sim_loop_only:  # agent_step.cpp has its own schedule: counted once
        runs.insert(0, ("agent_step", "agent_step", ("direct",)))
    res = {}
    for name, exe, args in runs:
        a, b = callgrind_ir(exe, N, s1, *args), callgrind_ir(exe, N, s2, *args)
        res[name] = (b - a) / (N * (s2 - s1))
    # The shared loops' SSE2 baseline copy (the one every x86-64 CPU can run).
    env = dict(os.environ, QCDOS_SIMD="baseline")
    a, b = (callgrind_ir("sim_loop", N, s, "shared", *extra, env=env) for s in (s1, s2))
    res["sim_shared_baseline"] = (b - a) / (N * (s2 - s1))
    if sim_loop_only:
        return res
    # The hand-written faithful loop (benchmarks/faithful_floor.cpp); each run
    # exits with 1 unless its trace equals run_network's faithful trace bit for bit.
    for name in ("faithful_floor", "faithful_floor_avx2"):
        if os.path.exists(os.path.join(BUILD, name)):
            subprocess.run([os.path.join(BUILD, name), str(N), str(s2), *extra], check=True, capture_output=True)
            a, b = callgrind_ir(name, N, s1, *extra), callgrind_ir(name, N, s2, *extra)
            res[name] = (b - a) / (N * (s2 - s1))
    return res


def floor_wall(N, steps):
    """One run of faithful_floor at N agents: (firmware loop s, hand-written loop s), one thread each."""
    r = subprocess.run([os.path.join(BUILD, "faithful_floor"), str(N), str(steps)], capture_output=True, text=True,
                       check=True)
    m = re.search(r"run_network faithful ([0-9.]+) s, floor ([0-9.]+) s", r.stdout)
    return float(m.group(1)), float(m.group(2))


def allocations(N, s1, s2):
    res = {}
    for mode in ("faithful", "shared"):
        counts = []
        for s in (s1, s2):
            r = subprocess.run([os.path.join(BUILD, "sim_loop"), str(N), str(s), mode], capture_output=True, text=True,
                               check=True)
            counts.append(int(re.search(r"allocations=(\d+)", r.stdout).group(1)))
        res[mode] = counts
    return res


MEM_SNIPPET = """
import sys
sys.path.insert(0, {root!r})
from benchmarks.run import oscillator
from qcdos.simulate import simulate
sc = oscillator({N})
simulate(oscillator(8), None, 1, mode={mode!r})  # load everything once

def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024

# Give freed heap pages back to the OS first (building the graph left many), or
# the simulator's allocations reuse them and do not show up as RSS growth.
import ctypes, gc
gc.collect()
ctypes.CDLL("libc.so.6").malloc_trim(0)
# Reset the peak-RSS mark (Linux: clear_refs 5), so that VmHWM after the call is
# the peak *during* the simulation: kernel state (agents, plants, neighbour
# tables) + the 2-instant trace, which run_network frees before returning.
open("/proc/self/clear_refs", "w").write("5")
before = status("VmRSS")
tr = simulate(sc, None, 1, mode={mode!r})
print(status("VmHWM") - before, tr.meta["bytes_per_agent"])
"""


def memory(Ns, mode):
    rows = []
    for N in Ns:
        r = subprocess.run([sys.executable, "-c", MEM_SNIPPET.format(root=ROOT, N=N, mode=mode)],
                           capture_output=True, text=True, check=True)
        rss, bpa = r.stdout.split()
        rows.append((N, int(rss), int(bpa)))
    N = np.array([r[0] for r in rows], float)
    B = np.array([r[1] for r in rows], float)
    slope, icpt = np.polyfit(N, B, 1)
    resid = float(np.max(np.abs(B - (slope * N + icpt)) / B))
    return {"points": rows, "bytes_per_agent_fit": float(slope), "intercept": float(icpt), "max_rel_residual": resid}


def simulate_simd_level():
    from qcdos import examples
    from qcdos.simulate import simulate

    ex = examples.paper_general()
    return simulate(ex.scenario, None, 1, mode="shared").meta["simd"]


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", default=None)
    ap.add_argument("--instructions-only", action="store_true",
                    help="compile sim_loop and print only the simulator's instructions per agent-instant")
    a = ap.parse_args(argv)
    if a.instructions_only:
        compile_tools(sim_loop_only=True)
        Ni = 1000
        res = {"instructions": instructions(Ni, 10, 30, sim_loop_only=True),
               "instructions_nodos": instructions(Ni, 10, 30, dos=False, sim_loop_only=True)}
        for key, label in (("sim_faithful", "faithful"), ("sim_shared", "shared (best copy)"),
                           ("sim_shared_baseline", "shared (SSE2 copy)")):
            print(f"{label:20s} DoS {res['instructions'][key]:8.2f}   no DoS {res['instructions_nodos'][key]:8.2f}")
        if a.json:
            with open(a.json, "w") as f:
                json.dump(res, f, indent=1)
        return
    import qcdos
    from qcdos import examples

    res = {"quick": a.quick, "cpu_count": os.cpu_count()}
    # (1) paper general example, 2000 instants, its DoS pattern repeated.
    ex = examples.paper_general()
    steps1 = 2000
    base = ex.dos.jammed(ex.steps, ex.scenario.delta_t)
    mask = np.resize(base[1:], steps1 + 1)
    mask[0] = False
    res["N4"] = wall_times(ex.scenario, mask, steps1, 3 if a.quick else 5)
    # (2), (3) oscillators.
    N2, s2 = (2000, 200) if a.quick else (10_000, 1000)
    N3, s3 = (20_000, 20) if a.quick else (100_000, 100)
    t = time.perf_counter()
    sc2 = oscillator(N2)
    res["setup_N2_s"] = time.perf_counter() - t
    res["N2"] = wall_times(sc2, None, s2, 5)  # best of 5: first runs pay fresh-memory page faults
    res["N2x"] = wall_times(sc2, None, s2, 5, record=("x",))  # the plant states only, every backend
    sc3 = oscillator(N3)
    res["N3"] = wall_times(sc3, None, s3, 3)
    res["sizes"] = {"N2": [N2, s2], "N3": [N3, s3]}
    res["fixed_overhead"] = fixed_overhead()
    res["batch_rate"] = batch_rate()
    res["setup_ns_per_agent"] = {N2: setup_cost(sc2), N3: setup_cost(sc3)}
    # (4) instructions and allocations.
    compile_tools()
    Ni = 500 if a.quick else 1000
    res["instructions"] = instructions(Ni, 10, 30)
    res["instructions_nodos"] = instructions(Ni, 10, 30, dos=False)
    res["simd"] = simulate_simd_level()
    res["allocations"] = allocations(Ni, 10, 30)
    res["floor_wall"] = floor_wall(N2, s2)
    res["first_touch"] = {t: first_touch(N2, s2, t) for t in (1, os.cpu_count() or 1)}
    res["first_touch_x"] = first_touch(N2, s2, os.cpu_count() or 1, "x")
    res["trace_first_touch"] = trace_first_touch(N2, s2)
    # (5) memory.
    Ns = [5_000, 10_000, 20_000] if a.quick else [10_000, 30_000, 100_000]
    res["memory"] = {m: memory(Ns, m) for m in ("faithful", "shared")}

    def ratio(case):
        return res[case]["reference"] / res[case]["faithful"], res[case]["reference"] / res[case]["shared"]

    lines = []
    ok = lambda c: "met" if c else "MISSED"
    lines.append(f"{'case':34s} {'faithful s':>11s} {'shared s':>10s} {'shared 1T s':>12s} {'reference s':>12s} "
                 f"{'ref/faith':>10s} {'ref/shared':>10s} {'ref/shared1T':>12s}")
    for case, label in (("N4", f"N=4 paper_general, {steps1} instants"), ("N2", f"N={N2} oscillator, {s2} instants"),
                        ("N2x", f"  same, record=('x',)"), ("N3", f"N={N3} oscillator, {s3} instants")):
        r = res[case]
        rf, rs = ratio(case)
        lines.append(f"{label:34s} {r['faithful']:11.4f} {r['shared']:10.4f} {r['shared_1thread']:12.4f} "
                     f"{r['reference']:12.4f} {rf:10.1f} {rs:10.1f} {r['reference'] / r['shared_1thread']:12.1f}")
    lines.append(f"(threads at N={N2}: faithful {res['N2']['faithful_threads']}, shared {res['N2']['shared_threads']}, "
                 f"shared 1T 1; reference: NumPy, one thread)")
    ins, ins0 = res["instructions"], res["instructions_nodos"]
    lines.append(f"instructions / agent-instant (n=2, degree 4, double, N={Ni}, steps 30-10; every 5th instant "
                 f"jammed | no DoS): Agent step {ins['agent_step']:.1f}, sim faithful {ins['sim_faithful']:.1f} | "
                 f"{ins0['sim_faithful']:.1f}, sim shared {ins['sim_shared']:.1f} | {ins0['sim_shared']:.1f} "
                 f"({res['simd']} copy; SSE2 baseline copy {ins['sim_shared_baseline']:.1f} | "
                 f"{ins0['sim_shared_baseline']:.1f})")
    floor = f"hand-written faithful loop without the firmware (benchmarks/faithful_floor.cpp, trace identical): " \
            f"{ins['faithful_floor']:.1f} | {ins0['faithful_floor']:.1f} (SSE2)"
    if "faithful_floor_avx2" in ins:
        floor += f", {ins['faithful_floor_avx2']:.1f} | {ins0['faithful_floor_avx2']:.1f} (same source, -mavx2)"
    lines.append(floor)
    fw, ff = res["floor_wall"]
    lines.append(f"  the same two loops at N={N2} x {s2} instants, one thread, pre-touched buffers: firmware "
                 f"{fw:.4f} s, hand-written {ff:.4f} s ({fw / ff:.1f}x)")
    for t, ft in res["first_touch"].items():
        lines.append(f"shared kernel, N={N2} x {s2} instants, {ft['threads']} thread(s): {ft['fresh']:.4f} s into fresh "
                     f"buffers, {ft['pretouched']:.4f} s into pre-touched ones (first-touch page faults: "
                     f"{ft['fresh'] / ft['pretouched']:.1f}x)")
    fx = res["first_touch_x"]
    lines.append(f"shared kernel recording x only, {fx['threads']} thread(s): {fx['fresh']:.4f} s fresh, "
                 f"{fx['pretouched']:.4f} s pre-touched; state_moments over x (for Trace.resolution_lost): "
                 f"{fx['moments']:.4f} s")
    tt = res["trace_first_touch"]
    lines.append(f"allocating that trace's NumPy arrays and touching each 4 KiB page once: {tt:.4f} s, so with only "
                 f"this cost C++ / reference would be {res['N2']['reference'] / tt:.1f}")
    al = res["allocations"]
    lines.append(f"heap allocations in run_network (10 / 30 steps): faithful {al['faithful']}, shared {al['shared']}")
    for m in ("faithful", "shared"):
        mm = res["memory"][m]
        lines.append(f"memory {m}: fit {mm['bytes_per_agent_fit']:.0f} B/agent (peak RSS during a 1-instant run: state + tables + trace), "
                     f"kernel state {mm['points'][0][2]} B/agent, max rel. residual of linear fit {mm['max_rel_residual']:.3f}")
    fo, br = res["fixed_overhead"], res["batch_rate"]
    lines.append(f"simulate() fixed overhead (paper_general, N=4, 1 instant, shared): {fo['median'] * 1e6:.1f} us "
                 f"per call, thread CPU time (median of 7 blocks of 300 calls; {fo['min'] * 1e6:.1f}-{fo['max'] * 1e6:.1f})")
    lines.append(f"simulate_many, 1000 runs of paper_general (N=4, 100 instants, shared, 2-D mask array, every CPU): "
                 f"{br['median']:.3g} runs/s (median of 5; {br['min']:.3g}-{br['max']:.3g})")
    lines.append("setup, 1-instant shared run, x only, one thread: " + ", ".join(
        f"N={n}: {v:.0f} ns/agent" for n, v in res["setup_ns_per_agent"].items()))
    rf4, rs4 = ratio("N4")
    rf2, rs2 = ratio("N2")
    rf2x, rs2x = ratio("N2x")
    tg = {
        "C++ >= 100x reference, N=4 (faithful)": rf4 >= 100, "C++ >= 100x reference, N=4 (shared)": rs4 >= 100,
        f"faithful >= 5x reference, N={N2}": rf2 >= 5, f"C++ >= 10x reference, N={N2} (shared)": rs2 >= 10,
        f"faithful >= 5x reference, N={N2}, record=('x',)": rf2x >= 5,
        f"C++ >= 10x reference, N={N2}, record=('x',) (shared)": rs2x >= 10,
        f"shared <= 120 instr/agent-instant ({res['simd']} copy), with and without DoS":
            max(ins["sim_shared"], ins0["sim_shared"]) <= 120,
        "shared <= 120 instr/agent-instant (SSE2 baseline copy), with and without DoS":
            max(ins["sim_shared_baseline"], ins0["sim_shared_baseline"]) <= 120,
        f"shared <= 80 instr/agent-instant, both SIMD copies, with and without DoS":
            max(ins["sim_shared"], ins0["sim_shared"], ins["sim_shared_baseline"], ins0["sim_shared_baseline"]) <= 80,
        "faithful <= 1.3x the floor loop's instructions (SSE2), with and without DoS":
            max(ins["sim_faithful"] / ins["faithful_floor"], ins0["sim_faithful"] / ins0["faithful_floor"]) <= 1.3,
        "simulate() fixed overhead (N=4, 1 instant) <= 30 us": fo["median"] <= 30e-6,
        "simulate_many >= 1e5 runs/s (paper_general, every CPU)": br["median"] >= 1e5,
        "no heap allocation in the instant loop": all(c[0] == c[1] for c in al.values()),
        "memory linear in agents (+edges)": all(res["memory"][m]["max_rel_residual"] < 0.05 for m in res["memory"]),
    }
    # (6) against the loop a user would write instead (benchmarks/peer.py): numba.
    try:
        import numba  # noqa: F401
    except ImportError:
        lines.append("numba peer: SKIPPED (pip install '.[bench]')")
    else:
        import peer

        rows = [fn(3 if a.quick else 7) for _, fn in peer.cases(a.quick)]
        res["peer"] = rows
        lines.append("against numba (benchmarks/numba_shared.py, bit-identical): " + peer.NOTE)
        lines.append(peer.table(rows))
        for row in rows:
            tg[f"qcdos >= 2x numba, {row['case']} (1 thread vs serial; threads vs prange)"] = (
                row["ratio_serial"] <= peer.TARGET_RATIO and row["ratio_parallel"] <= peer.TARGET_RATIO)
    lines.append("targets:")
    for k, v in tg.items():
        lines.append(f"  {k:76s} {ok(v)}")
    res["targets"] = tg
    text = "\n".join(lines)
    print(text)
    res["table"] = text
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1, default=str)


if __name__ == "__main__":
    main()
