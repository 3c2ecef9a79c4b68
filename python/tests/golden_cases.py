"""The cases whose traces are stored in ``golden/`` (written by ``scripts/make_golden_traces.py``).

Each case is a name and a function returning a :class:`qcdos.Trace`. The stored
files were produced by the code before the simulator's restructuring; the test
``test_golden.py`` reruns every case and requires the same arrays bit for bit.
Cases with out-of-model per-link loss are marked ``loss=True``: a protocol that
recovers from lost packets changes them on purpose, global-DoS cases never.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import qcdos

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).resolve().parent / "golden"


def _example(name):
    return getattr(qcdos.examples, name)(seed=0)


def _toml(name):
    return qcdos.config.load_config(ROOT / "examples" / f"{name}.toml")


def _run(example, **kw):
    return qcdos.simulate(example.scenario, example.dos, example.steps, **kw)


def _cases():
    cases = {}
    for ex_name in ("paper_general", "paper_scalar"):
        for mode in ("faithful", "shared"):
            for dtype in (np.float64, np.float32):
                tag = "f64" if dtype is np.float64 else "f32"
                cases[f"{ex_name}_{mode}_{tag}"] = (
                    False, lambda e=ex_name, m=mode, d=dtype: _run(_example(e), mode=m, dtype=d))
        cases[f"{ex_name}_reference"] = (
            False, lambda e=ex_name: _run(_example(e), backend="reference"))
        cases[f"{ex_name}_faithful_bytes"] = (
            False, lambda e=ex_name: _run(_example(e), wire="bytes"))
        cases[f"{ex_name}_faithful_dynamic"] = (
            False, lambda e=ex_name: _run(_example(e), storage="dynamic"))
    for toml in ("paper_general_strong_dos", "ring_double_integrator"):
        for mode in ("faithful", "shared"):
            cases[f"{toml}_{mode}"] = (False, lambda t=toml, m=mode: _run(_toml(t), mode=m))
    # A larger regular graph (ring of degree 4, N = 40) exercises the unrolled
    # shared kernel and the thread team.
    ring = _toml("ring_double_integrator")
    for mode in ("faithful", "shared"):
        cases[f"ring_threads2_{mode}"] = (
            False, lambda m=mode: _run(ring, mode=m, threads=2))
    # Out-of-model loss with the loss-recovery protocol (docs/recovery.md): i.i.d. loss realised by
    # qcdos.loss.IidLoss(0.02) with seed 1 (packets lost at k = 11, 16, 30, 31, 43, 54, 77, 81), so the
    # stored trace covers detection, refreshes, recoveries and adoptions. (Before the protocol this case
    # was link_loss=0.002 with the C++ generator; IidLoss(0.002) with seed 1 loses nothing in 100 instants.)
    cases["paper_general_loss_faithful"] = (
        True, lambda: qcdos.simulate(_example("paper_general").scenario, None, 100,
                                     link_loss=0.02, seed=1))
    return cases


CASES = _cases()
