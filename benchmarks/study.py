"""Study benchmarks (not part of the test suite).

    python benchmarks/study.py [--json out.json]

Measures what a study spends its time on: generating DoS masks with the C++
families (qcdos.dos_families) against the Python route (one random_schedule
per seed, then DosSchedule.jammed), simulate_many summaries of the paper's
general example (runs per second at 100 and 2000 instants), and one cell of
the shipped study end to end (compute_cell: masks, runs, table).
"""

from __future__ import annotations

import argparse
import json
import time


def best_of(fn, repeats=5):
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    import qcdos
    from qcdos import dos_families, examples
    from qcdos.study import compute_cell, load_study

    res = {}
    seeds = list(range(1000))
    res["masks_cpp_s_per_1000"] = best_of(lambda: dos_families.random_masks(100, 15, 1.9, 0.1, seeds))
    res["masks_python_s_per_1000"] = best_of(
        lambda: [qcdos.random_schedule(10.0, 15, 1.9, s, delta_t=0.1).jammed(100, 0.1) for s in seeds], 2)
    ex = examples.paper_general()
    for steps in (100, 2000):
        masks = dos_families.random_masks(steps, 15 * steps // 100, 1.9 * steps / 100, 0.1, seeds)
        t = best_of(lambda: qcdos.simulate_many(ex.scenario, masks, steps, mode="shared", progress=False), 3)
        res[f"simulate_many_runs_per_s_{steps}"] = len(seeds) / t
    spec = load_study("examples/study_paper_general.toml")
    cell = spec.cells()[40]
    res["study_cell_s"] = best_of(lambda: compute_cell(spec, cell), 3)
    res["study_cell_runs"] = len(cell.seeds)
    print(f"1000 masks (15 bursts, 19 instants in 100): C++ {res['masks_cpp_s_per_1000'] * 1e3:.2f} ms, "
          f"Python random_schedule + jammed {res['masks_python_s_per_1000'] * 1e3:.1f} ms "
          f"({res['masks_python_s_per_1000'] / res['masks_cpp_s_per_1000']:.0f}x)")
    for steps in (100, 2000):
        print(f"simulate_many summaries, paper general, {steps} instants: "
              f"{res[f'simulate_many_runs_per_s_{steps}']:.0f} runs/s")
    print(f"one study cell ({res['study_cell_runs']} runs of {spec.steps} instants, table included): "
          f"{res['study_cell_s'] * 1e3:.1f} ms")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=2)


if __name__ == "__main__":
    main()
