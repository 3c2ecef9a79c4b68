"""Reliability of the loss-recovery protocol (docs/recovery.md) on the paper's general example.

Measures what docs/reliability.md quotes ("Lost packets"):

(a) every single lost packet (every directed link x every instant 1..60, no
    DoS otherwise): whether every slot is live, every copy equal to its
    sender and every theta equal within the documented bound (the (D+4)-th
    non-jammed instant after the loss, D the graph's diameter) and whether
    the run reaches consensus (disagreement ratio < 1e-2, qcdos.summarize)
    by instant 88;
(b) i.i.d. loss p in {0, 0.1 %, 1 %, 5 %, 10 %, 20 %}, without DoS and with
    the paper's DoS (qcdos.examples.paper_general(seed).dos: the paper's
    random DoS, one realisation per seed), 1000 seeds each: consensus
    fraction, instants to resync after a loss (median, max), refresh
    overhead in bits per instant, and the check "at p = 1 % at least 99 % of
    the runs that reach consensus at p = 0 still do";
(c) figures of a Gilbert-Elliott burst case and a receiver-down case;
(d) the cells of (b) on qcdos.examples.paper_general_neutral (the same
    example with A / rho(A), so that double resolves the disagreement at any
    horizon), at the paper's 10 s and at 30 s, with the paper's DoS density:
    whether a run that misses the threshold at 100 instants is late or lost.

Usage::

    python benchmarks/reliability.py [--backend auto|faithful|reference] [--seeds 1000] [--out docs/figures]

``auto`` (default) runs faithful mode of the C++ simulator when the compiled
module takes a loss realisation (``qcdos.simulate.core_supports_drops()``),
else the NumPy reference model (the same protocol, implemented
independently; much slower). Writes ``reliability.json``, ``reliability.md``
and ``reliability_burst.png``, ``reliability_receiver_down.png`` into
``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

import qcdos
from qcdos import examples
from qcdos.batch import CONSENSUS_THRESHOLD, summarize
from qcdos.loss import GilbertElliott, IidLoss, ReceiverDown, directed_links
from qcdos.simulate import core_supports_drops

PROBABILITIES = (0.0, 0.001, 0.01, 0.05, 0.1, 0.2)
SINGLE_DROP_STEPS = 88  # double resolves this example's disagreement up to instant 88 (rho(A) = 1.27)
STEPS = 100
#: (d): the neutral variant (rho(A) = 1) at the paper's horizon and at three times it.
NEUTRAL_HORIZONS = (10.0, 30.0)


# --------------------------------------------------------------------------- helpers

def diameter(sc) -> int:
    """Hop diameter of the scenario's graph (breadth-first search from every agent)."""
    indptr, indices, _ = sc.adjacency_lists()
    best = 0
    for s in range(sc.N):
        dist = np.full(sc.N, -1)
        dist[s] = 0
        frontier = [s]
        while frontier:
            nxt = []
            for i in frontier:
                for j in indices[indptr[i]:indptr[i + 1]]:
                    if dist[j] < 0:
                        dist[j] = dist[i] + 1
                        nxt.append(int(j))
            frontier = nxt
        best = max(best, int(dist.max()))
    return best


def synced(trace) -> np.ndarray:
    """Per instant: every slot live, every live copy equal to its sender, every theta equal."""
    return (trace.stale_links == 0) & (trace.copy_mismatches == 0) & (trace.theta_max == trace.theta_min)


def resync_delays(trace) -> tuple[list, int]:
    """For every instant with a loss: instants until the network is next in sync (censored ones counted)."""
    ok = synced(trace)
    delays, censored = [], 0
    for k in np.flatnonzero(trace.losses):
        after = np.flatnonzero(ok[k:])
        if after.size:
            delays.append(int(after[0]))
        else:
            censored += 1
    return delays, censored


def bound_instant(trace, last_loss: int, D: int) -> int | None:
    """The (D+4)-th non-jammed instant after last_loss (None beyond the horizon)."""
    open_ = np.flatnonzero(~trace.jammed[last_loss + 1:]) + last_loss + 1
    return int(open_[D + 3]) if open_.size > D + 3 else None


def packet_sizes(n: int, R: int) -> dict:
    """Bytes of normal and refresh packets, from qcdos.packet_size when it knows the profiles,
    else from the format of docs/recovery.md (header, indices, refresh payload, CRC)."""
    out = {}
    try:
        for profile in ("full", "compact"):
            out[profile] = {"normal": qcdos.packet_size(n, R, profile=profile),
                            "refresh_float32": qcdos.packet_size(n, R, profile=profile, refresh=True,
                                                                 scalar="float32"),
                            "refresh_float64": qcdos.packet_size(n, R, profile=profile, refresh=True,
                                                                 scalar="float64")}
        out["source"] = "qcdos.packet_size"
    except TypeError:  # a build without the version-2 packet API
        bits = math.ceil(math.log2(2 * R + 1))
        indices = math.ceil(n * bits / 8)
        for profile, header in (("full", 15), ("compact", 5)):
            normal = header + indices + 2
            out[profile] = {"normal": normal, "refresh_float32": normal + 2 + (n + 1) * 4,
                            "refresh_float64": normal + 2 + (n + 1) * 8}
        out["source"] = "docs/recovery.md format"
    return out


class Runner:
    def __init__(self, backend: str):
        self.backend = backend

    def __call__(self, sc, dos, steps, loss, seed=0):
        kw = dict(backend="reference") if self.backend == "reference" else dict(backend="cpp", mode="faithful")
        return qcdos.simulate(sc, dos, steps, loss=loss, seed=seed, **kw)


# --------------------------------------------------------------------------- (a)

def single_drops(run: Runner, sc, D: int) -> dict:
    rows = []
    for sender, receiver in directed_links(sc):
        for k in range(1, 61):
            t = run(sc, None, SINGLE_DROP_STEPS, np.array([[k, sender, receiver]], np.int64))
            ok = synced(t)
            bound = bound_instant(t, k, D)
            first_sync = k + int(np.flatnonzero(ok[k:])[0]) if ok[k:].any() else None
            summ = summarize(t)
            rows.append({"k": k, "sender": int(sender), "receiver": int(receiver),
                         "within_bound": bool(bound is not None and ok[bound:].all()),
                         "resync_delay": None if first_sync is None else first_sync - k,
                         "consensus": bool(summ["consensus"]), "outcome": summ["outcome"],
                         "ratio": float(summ["ratio_resolved"]), "overflow_first": int(summ["overflow_first"])})
    n = len(rows)
    failures = [r for r in rows if not r["consensus"]]
    delays = [r["resync_delay"] for r in rows if r["resync_delay"] is not None]
    return {"runs": n, "steps": SINGLE_DROP_STEPS, "diameter": D, "bound": f"D + 4 = {D + 4} instants after the loss",
            "within_bound_fraction": sum(r["within_bound"] for r in rows) / n,
            "consensus_fraction": sum(r["consensus"] for r in rows) / n,
            "resync_delay_median": float(np.median(delays)), "resync_delay_max": int(max(delays)),
            "failures": [{k: r[k] for k in ("k", "sender", "receiver", "outcome", "ratio", "overflow_first")}
                         for r in failures],
            "failure_outcomes": {o: sum(r["outcome"] == o for r in failures) for o in {r["outcome"] for r in failures}}}


# --------------------------------------------------------------------------- (b)

def iid_sweep(run: Runner, seeds: int, sizes: dict, n: int, N: int, progress, dos_cases=(False, True),
              make_example=examples.paper_general, steps: int = STEPS) -> dict:
    """Cells of (b): one per (DoS, p); ``make_example(seed)`` gives the scenario
    and the DoS of each seed, ``steps`` the horizon in instants."""
    extra_bits = 8 * (sizes["full"]["refresh_float64"] - sizes["full"]["normal"])
    extra_bits32 = 8 * (sizes["full"]["refresh_float32"] - sizes["full"]["normal"])
    out = {}
    for with_dos in dos_cases:
        consensus = {}
        for p in PROBABILITIES:
            flags, delays, censored, refreshes, losses = [], [], 0, 0, 0
            for seed in range(seeds):
                ex = make_example(seed)
                t = run(ex.scenario, ex.dos if with_dos else None, steps, IidLoss(p), seed)
                flags.append(bool(summarize(t)["consensus"]))
                d, c = resync_delays(t)
                delays += d
                censored += c
                refreshes += int(t.refreshes.sum())
                losses += int(t.losses.sum())
            consensus[p] = np.array(flags)
            key = f"{'dos' if with_dos else 'no_dos'}/p={p:g}"
            base = consensus[0.0]
            out[key] = {
                "dos": with_dos, "p": p, "runs": seeds, "steps": steps,
                "consensus_fraction": float(np.mean(flags)),
                "kept_consensus_of_p0": (float(np.mean(consensus[p][base])) if base.any() else None),
                "losses_per_run": losses / seeds,
                "loss_events": len(delays) + censored,
                "resync_median": float(np.median(delays)) if delays else None,
                "resync_max": int(max(delays)) if delays else None,
                "resync_censored": censored,
                "refreshes_per_run": refreshes / seeds,
                "overhead_bits_per_instant": refreshes * extra_bits / (seeds * steps),
                "overhead_bits_per_instant_per_agent": refreshes * extra_bits / (seeds * steps * N),
                "overhead_bits_per_instant_float32": refreshes * extra_bits32 / (seeds * steps),
            }
            progress(key, out[key])
    return out


# --------------------------------------------------------------------------- (c)

def figure(trace, title: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = np.arange(trace.steps + 1)
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    lossy = np.flatnonzero(trace.losses)
    stale = np.flatnonzero(trace.stale_links)
    for ax in axes:
        for kk in lossy:
            ax.axvspan(kk - 0.5, kk + 0.5, color="tab:red", alpha=0.15, lw=0)
        for kk in np.flatnonzero(trace.jammed):
            ax.axvspan(kk - 0.5, kk + 0.5, color="0.6", alpha=0.3, lw=0)
    d = trace.disagreement()
    axes[0].semilogy(k, d, color="k", lw=1.2, label="max_i |δ_i(k)|")
    axes[0].set_ylabel("disagreement")
    axes[0].legend(loc="upper right")
    axes[1].semilogy(k, trace.theta_max, color="tab:blue", lw=1.2, label="max_i θ_i")
    axes[1].semilogy(k, trace.theta_min, color="tab:orange", lw=1.0, ls="--", label="min_i θ_i")
    axes[1].set_ylabel("θ")
    axes[1].legend(loc="upper right")
    axes[2].bar(k, trace.losses, color="tab:red", width=0.8, label="packets lost")
    axes[2].step(k, trace.stale_links, where="mid", color="tab:purple", lw=1.2, label="slots not live")
    axes[2].plot(k[trace.refreshes > 0], trace.refreshes[trace.refreshes > 0], "g^", ms=4, label="refreshes")
    axes[2].set_ylabel("count")
    axes[2].set_xlabel("instant k")
    axes[2].legend(loc="upper right")
    axes[0].set_title(title + (f"  (lost packets: red; slots not live from k = {stale[0]})" if stale.size else ""),
                      fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figures(run: Runner, out: Path) -> dict:
    sc = examples.paper_general().scenario
    burst = GilbertElliott(p_good_to_bad=0.01, p_bad_to_good=0.3)
    t = run(sc, None, STEPS, burst, 3)
    figure(t, f"Gilbert–Elliott bursts {burst!r}, seed 3", out / "reliability_burst.png")
    burst_info = {"model": repr(burst), "seed": 3, "losses": int(t.losses.sum()),
                  "consensus": bool(summarize(t)["consensus"]), "outcome": summarize(t)["outcome"]}
    down = ReceiverDown(0, 20, 25)
    t = run(sc, None, STEPS, down, 0)
    figure(t, f"{down!r} (the hub hears nothing)", out / "reliability_receiver_down.png")
    down_info = {"model": repr(down), "losses": int(t.losses.sum()), "consensus": bool(summarize(t)["consensus"]),
                 "outcome": summarize(t)["outcome"],
                 "all_synced_from": int(np.flatnonzero(~synced(t))[-1] + 1)}
    return {"burst": burst_info, "receiver_down": down_info}


# --------------------------------------------------------------------------- report

def markdown(result: dict) -> str:
    a = result["single_drops"]
    lines = [f"Backend: {result['backend']}; {result['seeds']} seeds per cell; measured {result['date']}.", "",
             "| single lost packet (6 links x 60 instants) | value |", "|---|---:|",
             f"| runs | {a['runs']} |",
             f"| all live, copies and θ equal within the bound ({a['bound']}) | {100 * a['within_bound_fraction']:.1f} % |",
             f"| instants to resync: median / max | {a['resync_delay_median']:g} / {a['resync_delay_max']} |",
             f"| consensus (ratio < 1e-2) by instant {a['steps']} | {100 * a['consensus_fraction']:.1f} % |",
             f"| runs without consensus, by outcome | {a['failure_outcomes']} |", "",
             *iid_table(result["iid"])]
    for steps, cells in (result.get("neutral_iid") or {}).items():
        lines += ["", f"paper_general_neutral (rho(A) = 1), {steps.split('=')[1]} instants:", "", *iid_table(cells)]
    return "\n".join(lines) + "\n"


def iid_table(cells: dict) -> list:
    lines = ["| DoS | p | consensus | kept of p = 0 | losses/run | resync median / max (censored) | refresh bits/instant (float64) |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for r in cells.values():
        kept = "—" if r["kept_consensus_of_p0"] is None else f"{100 * r['kept_consensus_of_p0']:.1f} %"
        rs = "—" if r["resync_median"] is None else f"{r['resync_median']:g} / {r['resync_max']} ({r['resync_censored']})"
        lines.append(f"| {'paper' if r['dos'] else 'none'} | {100 * r['p']:g} % | {100 * r['consensus_fraction']:.1f} % "
                     f"| {kept} | {r['losses_per_run']:.2f} | {rs} | {r['overhead_bits_per_instant']:.1f} |")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--backend", choices=("auto", "faithful", "reference"), default="auto")
    parser.add_argument("--seeds", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "figures")
    parser.add_argument("--skip", choices=("a", "b", "c", "d"), action="append", default=[])
    parser.add_argument("--dos", choices=("both", "none", "paper"), default="both",
                        help="(b) without DoS, with the paper's DoS, or both; the other half is kept from an "
                             "existing reliability.json in --out (to split a slow reference run in two)")
    args = parser.parse_args(argv)
    backend = args.backend
    if backend == "auto":
        backend = "faithful" if core_supports_drops() else "reference"
    if backend == "faithful" and not core_supports_drops():
        parser.error("this build of qcdos._core has no drops= keyword: use --backend reference")
    run = Runner(backend)
    sc = examples.paper_general().scenario
    D = diameter(sc)
    sizes = packet_sizes(sc.n, sc.R)
    result = {"backend": backend, "seeds": args.seeds, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "python": platform.python_version(), "numpy": np.__version__, "packet_sizes": sizes,
              "consensus_threshold": CONSENSUS_THRESHOLD, "steps": STEPS}
    args.out.mkdir(parents=True, exist_ok=True)
    json_path = args.out / "reliability.json"
    previous = json.loads(json_path.read_text()) if json_path.exists() else {}
    t0 = time.time()
    if "a" not in args.skip:
        result["single_drops"] = single_drops(run, sc, D)
        print("(a)", {k: v for k, v in result["single_drops"].items() if k != "failures"}, flush=True)
    else:
        result["single_drops"] = previous.get("single_drops")
    if "b" not in args.skip:
        dos_cases = {"both": (False, True), "none": (False,), "paper": (True,)}[args.dos]
        result["iid"] = dict(previous.get("iid") or {}) if args.dos != "both" else {}
        result["iid"].update(iid_sweep(run, args.seeds, sizes, sc.n, sc.N,
                                       lambda key, r: print("(b)", key, r, f"{time.time() - t0:.0f} s", flush=True),
                                       dos_cases))
        result["iid"] = {key: result["iid"][key] for key in sorted(result["iid"], key=lambda k: (
            k.startswith("dos/"), float(k.split("=")[1])))}
    else:
        result["iid"] = previous.get("iid")
    if "d" not in args.skip:
        result["neutral_iid"] = {}
        for horizon in NEUTRAL_HORIZONS:
            steps = int(round(horizon / 0.1))
            result["neutral_iid"][f"steps={steps}"] = iid_sweep(
                run, args.seeds, sizes, sc.n, sc.N,
                lambda key, r, steps=steps: print("(d)", steps, key, r, f"{time.time() - t0:.0f} s", flush=True),
                make_example=lambda seed, horizon=horizon: examples.paper_general_neutral(seed, horizon), steps=steps)
    else:
        result["neutral_iid"] = previous.get("neutral_iid")
    if "c" not in args.skip:
        result["figures"] = figures(run, args.out)
        print("(c)", result["figures"], flush=True)
    result["seconds"] = round(time.time() - t0, 1)
    json_path.write_text(json.dumps(result, indent=1) + "\n")
    if result.get("single_drops") and result.get("iid"):
        (args.out / "reliability.md").write_text(markdown(result))
    print("wrote", json_path, f"in {result['seconds']} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
