"""TOML scenario files: parsing, and error messages that name the file, the key and what was expected."""

from pathlib import Path

import numpy as np
import pytest

from qcdos.config import load_config
from qcdos.errors import ConfigError

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
BASE = (EXAMPLES / "paper_general.toml").read_text()


def _write(tmp_path, text, name="x.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _err(tmp_path, text) -> ConfigError:
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as ei:
        load_config(p)
    assert ei.value.source == str(p)
    assert str(ei.value).startswith(f"{p}: ")
    return ei.value


# examples/study_*.toml are study files (qcdos study, docs/studies.md), attack_*.toml attack files
# (qcdos attack, docs/adversary.md; loaded in test_adversary.py), not scenarios.
@pytest.mark.parametrize("path", sorted(p for p in EXAMPLES.glob("*.toml") if not p.name.startswith(("study_", "attack_"))),
                         ids=lambda p: p.name)
def test_shipped_examples_load(path):
    ex = load_config(path)
    assert ex.steps >= 1 and ex.scenario.N >= 4


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("study_*.toml")), ids=lambda p: p.name)
def test_shipped_studies_load(path):
    from qcdos.study import load_study

    spec = load_study(path)
    assert spec.cells() and spec.base.scenario.N >= 4


def test_negative_R_message(tmp_path):
    e = _err(tmp_path, BASE.replace("R = 5", "R = -3"))
    assert e.field == "quantizer.R"
    assert str(e).endswith("quantizer.R: expected an integer >= 1, got -3")


@pytest.mark.parametrize("old, new, key, words", [
    ("sigma = 0.5", "sigmma = 0.5", "quantizer.sigmma", "unknown key"),
    ("[zoom]", "[zooom]", "zooom", "unknown key"),
    ("gamma1 = 0.85", "gamma1 = 1.5", "zoom.gamma1", "0 < gamma1 < 1"),
    ("theta0 = 0.8", 'theta0 = "big"', "zoom.theta0", "expected a finite real number"),
    ("C = [[1.0, 2.0]]", "C = [[1.0, 2.0, 3.0]]", "system.C", "expected shape"),
    ("seed = 0", "seed = -1", "dos.seed", "expected an integer >= 0"),
    ('kind = "random"', 'kind = "randm"', "dos.kind", "expected one of"),
    ("n_intervals = 15", "n_intervals = 15\nperiod = 1.0", "dos.period", "not a parameter of kind = 'random'"),
    ("seed = 0\n", "", "dos.seed", "missing"),
    ("edges = [[0, 1], [0, 2], [0, 3]]", "edges = [[0, 1], [2, 3]]", "graph", "connected"),
    ("edges = [[0, 1], [0, 2], [0, 3]]", "edges = [[0, 1], [0, 2], [0, 3, -1.0]]", "graph.edges[2] weight", "> 0"),
    ("horizon = 10.0", "horizon = 10.0\nsteps = 100", "simulation", "exactly one"),
    ("x0 = [[1.0, -0.6], [-0.8, 0.9], [0.5, 1.0], [-1.0, -0.4]]", "x0 = [[1.0, -0.6]]", "initial.x0", "expected shape"),
    ("C_x0 = 1.0", "C_x0 = 0.5", "initial.C_x0", "max |x0|"),
])
def test_error_names_file_key_and_expectation(tmp_path, old, new, key, words):
    assert "\n" + old in BASE
    e = _err(tmp_path, BASE.replace("\n" + old, "\n" + new, 1))  # a line, not the header comment
    assert e.field == key
    assert words in str(e)


def test_invalid_toml_and_missing_file(tmp_path):
    e = _err(tmp_path, "A = [1, 2")
    assert e.field == "toml"
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "nope.toml")


def test_edges_with_weights_and_laplacian_agree(tmp_path):
    a = load_config(_write(tmp_path, BASE.replace("edges = [[0, 1], [0, 2], [0, 3]]",
                                                  "edges = [[0, 1, 2.0], [0, 2], [0, 3]]")))
    lap = "laplacian = [[4, -2, -1, -1], [-2, 2, 0, 0], [-1, 0, 1, 0], [-1, 0, 0, 1]]"
    b = load_config(_write(tmp_path, BASE.replace("edges = [[0, 1], [0, 2], [0, 3]]", lap), "y.toml"))
    assert np.array_equal(a.scenario.laplacian, b.scenario.laplacian)
    assert a.name == "paper_general"


@pytest.mark.parametrize("dos, jammed", [
    ('kind = "intervals"\nintervals = [[0.25, 0.2], [0.65, 0.1]]', [3, 4, 7]),
    ('kind = "mask"\njammed_instants = [2, 3, 9]', [2, 3, 9]),
    ('kind = "periodic"\nperiod = 5.0\nduty_cycle = 0.1\nphase = 0.05', [1, 2, 3, 4, 5, 51, 52, 53, 54, 55]),
    ('kind = "none"', []),
])
def test_dos_kinds(tmp_path, dos, jammed):
    text = BASE[:BASE.index("[dos]")] + "[dos]\n" + dos + "\n"
    ex = load_config(_write(tmp_path, text))
    assert np.flatnonzero(ex.dos.jammed(ex.steps, 0.1)).tolist() == jammed


def test_mask_list(tmp_path):
    mask = [0] * 101
    mask[5] = mask[6] = 1
    text = BASE[:BASE.index("[dos]")] + f'[dos]\nkind = "mask"\njammed = {mask}\n'
    ex = load_config(_write(tmp_path, text))
    assert np.flatnonzero(ex.dos.jammed(100, 0.1)).tolist() == [5, 6]
    bad = BASE[:BASE.index("[dos]")] + f'[dos]\nkind = "mask"\njammed = {mask[:50]}\n'
    e = _err(tmp_path, bad)
    assert e.field == "dos.jammed" and "steps+1 = 101" in str(e)
