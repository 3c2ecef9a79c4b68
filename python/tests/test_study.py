"""qcdos.study: grid, storage and resume, Dask, thresholds, the CLI subcommand."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pd = pytest.importorskip("pandas")

from qcdos import dos_families, simulate_many  # noqa: E402
from qcdos.errors import ConfigError  # noqa: E402
from qcdos.study import StudyInterrupted, StudyStore, load_study, parse_study, run_study  # noqa: E402
from qcdos.study.result import proportion_ci  # noqa: E402
from qcdos.study.runner import read_table  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _small(**over):
    data = {
        "name": "small", "scenario": "paper_general.toml",
        "study": {"steps": 60, "seeds": 12},
        "grid": {"R": [2, 5], "gamma1": 0.85},
        "dos": {"family": "fraction", "fraction": [0.1, 0.2, 0.3], "burst": 2.0},
    }
    for k, v in over.items():
        data[k] = v
    return parse_study(data, "small.toml", base_dir=EXAMPLES)


def test_table_rows_equal_the_batch_api_and_the_grid_view(tmp_path):
    spec = _small()
    res = run_study(spec, tmp_path, progress=False)
    t = res.table
    assert len(t) == 2 * 3 * 12 and res.computed == 6
    assert list(t["seed"][:12]) == list(range(12))
    # One cell recomputed by hand with the public pieces gives the same rows.
    sc = spec.base.scenario.replace(R=5)
    masks = dos_families.fraction_masks(60, 0.2, range(12), burst=2.0)
    direct = simulate_many(sc, masks, 60, mode="shared")
    rows = t[(t["R"] == 5) & (t["dos.fraction"] == 0.2)]
    for key in ("ratio", "ratio_resolved", "overflow_count", "overflow_first", "outcome", "consensus"):
        np.testing.assert_array_equal(rows[key].to_numpy(), direct[key], err_msg=key)
    assert np.all(rows["dos_jammed_instants"] == 12)
    view = res.grid("consensus")
    assert view.dims == ("R", "dos.fraction") and view.values.shape == (2, 3)
    assert view.sel(R=5, **{"dos.fraction": 0.2}) == direct["consensus"].mean()
    cells = res.cells()
    k, n = int(cells.loc[4, "consensus"]), int(cells.loc[4, "runs"])
    assert (cells.loc[4, "ci_low"], cells.loc[4, "ci_high"]) == proportion_ci(k, n)
    # Judging again with another verdict needs no rerun.
    strict = res.judged(allow_overflow=False)
    assert (strict["consensus"] <= t["consensus"]).all()
    assert (strict["consensus"] == (t["converged"] & (t["overflow_count"] == 0))).all()


def test_interrupted_study_resumes_only_the_missing_cells(tmp_path):
    spec = _small()
    whole = run_study(spec, tmp_path / "whole", progress=False).table
    with pytest.raises(StudyInterrupted):
        run_study(spec, tmp_path / "cut", progress=False, stop_after=2)
    store = StudyStore(tmp_path / "cut", spec)
    assert len(store.computed()) == 2 and len(list((tmp_path / "cut" / "cells").glob("*.csv"))) == 2
    resumed = run_study(spec, tmp_path / "cut", progress=False)
    assert resumed.computed == 4
    log = store.computed()
    assert len(log) == 6 and len(set(log)) == 6  # every cell computed exactly once over both runs
    pd.testing.assert_frame_equal(resumed.table, whole)
    again = run_study(spec, tmp_path / "cut", progress=False)
    assert again.computed == 0 and len(store.computed()) == 6
    pd.testing.assert_frame_equal(again.table, whole)
    # The table file on disk reloads bit for bit.
    pd.testing.assert_frame_equal(read_table(tmp_path / "cut" / "table.csv"), whole)


def test_a_changed_config_is_refused(tmp_path):
    run_study(_small(), tmp_path, progress=False)
    other = _small(study={"steps": 60, "seeds": 13})
    with pytest.raises(ConfigError) as info:
        run_study(other, tmp_path, progress=False)
    assert info.value.field == "out" and "different study" in str(info.value)


def test_dask_local_cluster_gives_the_local_rows(tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = _small()
    local = run_study(spec, tmp_path / "local", progress=False).table
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        remote = run_study(spec, tmp_path / "dask", scheduler=client, progress=False)
    assert remote.computed == 6
    pd.testing.assert_frame_equal(remote.table, local)


def test_threshold_searches_bracket_the_target(tmp_path):
    spec = _small(thresholds={"target": 0.8, "seeds": 12, "fraction": {"R": 5}, "R": {"fraction": 0.1},
                              "gamma2": {"R": 5, "fraction": 0.1, "range": [1.0, 1.4], "tol": 0.05}})
    res = run_study(spec, tmp_path, progress=False)
    th = res.thresholds
    f = th["fraction"]
    assert f.value is not None and f.at_threshold.passes and not f.beyond.passes
    assert f.beyond.value == pytest.approx(f.value + 1 / 60)  # neighbours in instants: the boundary
    assert (f.at_threshold.ci_low, f.at_threshold.ci_high) == proportion_ci(f.at_threshold.successes, 12)
    assert 0 < f.certified["fraction"] < 1 and f.certified["theorem1_level_bound"] == pytest.approx(0.32569, abs=1e-4)
    r = th["R"]
    assert r.at_threshold.passes and (r.beyond is None or (not r.beyond.passes and r.beyond.value == r.value - 1))
    lam = np.abs(np.linalg.eigvals(spec.base.scenario.A))  # 1.2731 (unstable) and 0.9593 (stable)
    assert r.certified["R_required"] > 1000
    assert r.certified["data_rate_floor_bits"] == pytest.approx(np.log2(lam.max())) == pytest.approx(0.34827, abs=1e-5)
    g = th["gamma2"]
    assert g.value is not None and g.at_threshold.passes and not g.beyond.passes
    assert g.value - g.beyond.value <= 0.05 + 1e-12
    assert g.certified["rho_A"] == pytest.approx(1.2730, abs=1e-4)
    # Evaluations are cells of the directory: a second run reads them all.
    assert run_study(spec, tmp_path, progress=False).computed == 0


@pytest.mark.parametrize("data,field", [
    ({"grid": {"Q": [1]}}, "grid.Q"),
    ({"dos": {"family": "fraction"}}, "dos.fraction"),
    ({"dos": {"family": "fraction", "fraction": 0.1, "period": 3}}, "dos.period"),
    ({"grid": {"R": [0, 2]}}, "grid.R"),
    ({"verdict": {"threshold": 0}}, "verdict.threshold"),
    ({"study": {"seeds": 0}}, "study.seeds"),
    ({"thresholds": {"target": 1.5}}, "thresholds.target"),
    ({"scenario": "missing.toml"}, "scenario"),
])
def test_bad_study_files_name_the_key(data, field):
    base = {"name": "bad", "scenario": "paper_general.toml", "dos": {"family": "none"}}
    base.update(data)
    with pytest.raises(ConfigError) as info:
        parse_study(base, "bad.toml", base_dir=EXAMPLES)
    assert info.value.field == field


def test_scenario_axes_graph_and_N(tmp_path):
    spec = _small(grid={"N": [4, 6], "graph": ["ring", "complete"], "K_scale": 1.0, "R": 8},
                  dos={"family": "periodic", "period": 10, "jammed": [1, 2], "phase": -1},
                  study={"steps": 40, "seeds": 3})
    res = run_study(spec, tmp_path, progress=False)
    assert res.grid("consensus").values.shape == (2, 2, 2)
    sc = spec.scenario_for({"N": 6, "graph": "ring"})
    assert sc.N == 6 and np.abs(sc.x0).max() <= spec.base.C_x0


def _cli(args, env=None):
    return subprocess.run([sys.executable, "-m", "qcdos", "study", *map(str, args)], capture_output=True,
                          text=True, env=dict(os.environ, **(env or {})), timeout=600)


def test_cli_killed_midway_then_rerun_finishes_only_the_missing_cells(tmp_path):
    cfg = tmp_path / "s.toml"
    cfg.write_text(f'name = "s"\nscenario = "{(EXAMPLES / "paper_general.toml").as_posix()}"\n'
                   '[study]\nsteps = 50\nseeds = 10\n[grid]\nR = [3, 5]\n'
                   '[dos]\nfamily = "fraction"\nfraction = [0.0, 0.2, 0.4]\n')
    out = tmp_path / "out"
    first = _cli([cfg, "--out", out, "--no-figure"], env={"QCDOS_STUDY_STOP_AFTER": "2"})
    assert first.returncode == 3, first.stderr
    assert "rerun to finish" in first.stderr
    pids = [line.split()[1] for line in (out / "computed.log").read_text().splitlines()]
    assert len(pids) == 2
    second = _cli([cfg, "--out", out, "--no-figure"])
    assert second.returncode == 0, second.stderr
    assert "(4 computed now" in second.stdout
    log = [line.split() for line in (out / "computed.log").read_text().splitlines()]
    assert len(log) == 6 and len({k for k, _ in log}) == 6 and len({p for _, p in log}) == 2
    whole = run_study(load_study(cfg), tmp_path / "whole", progress=False).table
    pd.testing.assert_frame_equal(read_table(out / "table.csv"), whole)


def test_shipped_study_runs_and_reports(tmp_path):
    """The shipped study (77 cells x 100 seeds and two threshold searches) through the CLI."""
    pytest.importorskip("matplotlib")
    out = tmp_path / "paper"
    done = _cli([EXAMPLES / "study_paper_general.toml", "--out", out])
    assert done.returncode == 0, done.stderr
    table = pd.read_csv(out / "table.csv")
    assert len(table) == 77 * 100 and table.groupby(["R", "dos.fraction"]).size().min() >= 100
    rep = json.loads((out / "report.json").read_text())
    f, r = rep["thresholds"]["fraction"], rep["thresholds"]["R"]
    assert f["value"] is not None and f["at_threshold"]["ci_low"] <= f["at_threshold"]["p"] <= f["at_threshold"]["ci_high"]
    assert r["value"] is not None and r["certified"]["R_required"] > r["value"]
    text = (out / "report.md").read_text()
    assert "Measured tolerable jammed fraction" in text and "Measured minimal R" in text
    for name in ("heatmap.png", "curves.png", "thresholds.png"):
        assert (out / name).stat().st_size > 10_000


def test_study_killed_with_sigkill_resumes_without_partial_cells(tmp_path):
    """A real kill (SIGKILL, no cleanup) while cells are being written: the rerun
    computes exactly the cells without a complete file, and the table equals an
    uninterrupted run's."""
    import signal
    import time

    cfg = tmp_path / "k.toml"
    cfg.write_text(f'name = "k"\nscenario = "{(EXAMPLES / "paper_general.toml").as_posix()}"\n'
                   '[study]\nsteps = 200\nseeds = 40\n[grid]\nR = [2, 3, 4, 5, 6, 8]\n'
                   '[dos]\nfamily = "fraction"\nfraction = [0.0, 0.1, 0.2, 0.3, 0.4]\n')
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "qcdos", "study", str(cfg), "--out", str(out), "--no-figure"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    cells_dir = out / "cells"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if cells_dir.exists() and len(list(cells_dir.glob("*.csv"))) >= 3:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    finished = {p.stem for p in cells_dir.glob("*.csv")}
    assert len(finished) >= 3
    rerun = _cli([cfg, "--out", out, "--no-figure"])
    assert rerun.returncode == 0, rerun.stderr
    assert f"({30 - len(finished)} computed now" in rerun.stdout
    log = [line.split()[0] for line in (out / "computed.log").read_text().splitlines()]
    assert len(log) == len(set(log))  # no cell computed twice
    # Every cell was computed once (a kill between a cell's rename and its log line leaves it unlogged).
    assert set(log) | finished == {c.key for c in load_study(cfg).cells()}
    whole = run_study(load_study(cfg), tmp_path / "whole", progress=False).table
    pd.testing.assert_frame_equal(read_table(out / "table.csv"), whole)
