"""benchmarks/reliability.py, run small: the parts docs/reliability.md quotes are produced and consistent."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import pytest

from qcdos.simulate import core_supports_drops

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.mark.skipif(not core_supports_drops(), reason="the compiled module takes no loss realisation")
def test_iid_and_neutral_parts_agree_where_they_share_seeds(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "reliability.py"), "--backend", "faithful",
                           "--seeds", "3", "--skip", "a", "--skip", "c", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    res = json.loads((tmp_path / "reliability.json").read_text())
    iid, neutral = res["iid"], res["neutral_iid"]
    assert set(neutral) == {"steps=100", "steps=300"}
    for key, cell in iid.items():
        short, long_ = neutral["steps=100"][key], neutral["steps=300"][key]
        assert (cell["steps"], short["steps"], long_["steps"]) == (100, 100, 300)
        # at the paper's horizon the neutral variant gets paper_general's DoS and the same
        # lost packets (the loss realisation depends on the seed and the links only)
        assert short["losses_per_run"] == cell["losses_per_run"], key
        if cell["p"] > 0:
            assert long_["losses_per_run"] > short["losses_per_run"], key
        else:
            assert long_["losses_per_run"] == 0 and long_["consensus_fraction"] == 1.0, key
