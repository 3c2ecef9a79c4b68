"""The qcdos command line: reproduce, run, design, help, and the missing-matplotlib path."""

import json
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from qcdos import cli
from qcdos.examples import paper_scalar
from qcdos.trace import Trace

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PNG = b"\x89PNG\r\n\x1a\n"


def _png_ok(path: Path):
    data = path.read_bytes()
    assert data[:8] == PNG
    assert len(data) > 20_000  # several panels with lines and markers, not an empty canvas


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    assert cli.main(["reproduce", "all", "--out", str(out)]) == 0
    return out, json.loads((out / "report.json").read_text())


def test_reproduce_general(reproduced):
    out, rep = reproduced
    g = rep["general"]
    assert g["dos"]["n"] == 15 and g["dos"]["jammed_time"] == pytest.approx(1.9, abs=1e-9)
    assert g["dos"]["level"] == pytest.approx(0.34, abs=1e-9)
    assert g["outcome"]["consensus"] is True
    assert g["outcome"]["overflow_count"] == 0
    assert g["outcome"]["max_abs_index"] <= g["outcome"]["R"] == 5
    assert g["outcome"]["bits_per_transmission"] == 8
    assert g["design"]["rho_J"] == pytest.approx(0.8146, abs=1e-4)
    assert g["design"]["R_below_theorem1_factor"] > 100
    assert any("times smaller" in s for s in g["verdict"])
    # the outcome agrees with the instant count
    assert g["unquantized"]["permits_consensus"] is True
    assert g["unquantized"]["jammed"] == g["dos"]["jammed_instants"]
    counts = [v for v in g["verdict"] if v.startswith("Instant count ")]
    assert len(counts) == 1 and counts[0].startswith("Instant count permits unquantized consensus: ")
    _png_ok(out / "paper_general.png")


def test_reproduce_scalar(reproduced):
    out, rep = reproduced
    s = rep["scalar"]
    assert s["dos"]["n"] == 28 and s["dos"]["jammed_time"] == pytest.approx(20.5, abs=1e-9)
    u, o = s["unquantized"], s["outcome"]
    assert u["jammed"] == s["dos"]["jammed_instants"]
    assert u["critical_fraction"] == pytest.approx(0.8134, abs=1e-4)
    # consistency: the count decides, and the simulation follows it
    assert u["permits_consensus"] == (u["jammed_fraction"] < u["critical_fraction"])
    assert o["consensus"] == u["permits_consensus"]
    assert (u["predicted_factor"] > 1) == (o["disagreement_ratio"] > 1)
    # seed 0: 208 of 250 instants jammed (0.832 > 0.8134), so the count forbids consensus;
    # the same count from the example's intervals in exact arithmetic (instant k at k/10 s)
    assert (s["dos"]["jammed_instants"], s["dos"]["steps"]) == (208, 250)
    ex = paper_scalar(seed=0)
    exact = sum(any(Fraction(a) <= Fraction(k, 10) < Fraction(a) + Fraction(b) for a, b in ex.dos.intervals)
                for k in range(1, 251))
    assert exact == 208
    assert u["permits_consensus"] is False and o["consensus"] is False
    counts = [v for v in s["verdict"] if v.startswith("Instant count ")]
    assert len(counts) == 1 and counts[0].startswith("Instant count does NOT permit unquantized consensus: ")
    assert "jammed fraction 0.832" in counts[0]
    _png_ok(out / "paper_scalar.png")
    md = (out / "report.md").read_text()
    assert "paper_general.png" in md and "jammed" in md


def test_strong_dos_fails_and_report_says_so(tmp_path):
    out = tmp_path / "strong"
    assert cli.main(["run", str(EXAMPLES / "paper_general_strong_dos.toml"), "--out", str(out)]) == 0
    rep = json.loads((out / "report.json").read_text())["paper_general_strong_dos"]
    assert rep["dos"]["level"] > 0.6
    assert rep["outcome"]["consensus"] is False and rep["outcome"]["diverged"] is True
    assert rep["verdict"][0].startswith("Consensus FAILED")
    assert "FAILED" in (out / "report.md").read_text()
    tr = Trace.from_npz(out / "paper_general_strong_dos.npz")
    assert tr.steps == 100 and np.isfinite(tr.x).all()
    _png_ok(out / "paper_general_strong_dos.png")


def test_design_prints_table(capsys):
    assert cli.main(["design", str(EXAMPLES / "paper_general.toml")]) == 0
    text = capsys.readouterr().out
    assert "rho(J)" in text and "0.814575" in text


def test_config_error_exit_code(tmp_path, capsys):
    bad = tmp_path / "x.toml"
    bad.write_text((EXAMPLES / "paper_general.toml").read_text().replace("\nR = 5", "\nR = -3"))
    assert cli.main(["design", str(bad)]) == 1
    assert f"{bad}: quantizer.R: expected an integer >= 1, got -3" in capsys.readouterr().err


def test_missing_matplotlib_hint(tmp_path, monkeypatch, capsys):
    for mod in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    from qcdos import plot

    with pytest.raises(plot.PlotUnavailableError, match=r'pip install "qcdos\[plot\]"'):
        plot.figure_scalar(None, None)
    assert cli.main(["reproduce", "scalar", "--out", str(tmp_path / "r")]) == 2
    assert 'pip install "qcdos[plot]"' in capsys.readouterr().err
    # without a figure, run still works
    assert cli.main(["run", str(EXAMPLES / "paper_scalar.toml"), "--out", str(tmp_path / "s"), "--no-figure"]) == 0
    assert (tmp_path / "s" / "report.json").exists()


def test_help_via_subprocess():
    r = subprocess.run([sys.executable, "-m", "qcdos", "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0
    assert "reproduce" in r.stdout and "qcdos reproduce all --out" in r.stdout


@pytest.mark.parametrize("cmd", ["reproduce", "run", "design"])
def test_subcommand_help_has_example(cmd, capsys):
    with pytest.raises(SystemExit) as ei:
        cli.main([cmd, "--help"])
    assert ei.value.code == 0
    out = capsys.readouterr().out
    assert "example:" in out and f"qcdos {cmd}" in out
