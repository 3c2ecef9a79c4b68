"""`qcdos reproduce bracket` at reduced effort: certified vs random vs adversarial vs unquantized."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import qcdos
from qcdos import cli
from qcdos.design import analyze
from qcdos.examples import paper_general

pytest.importorskip("matplotlib")


@pytest.fixture(scope="module")
def bracket(tmp_path_factory):
    out = tmp_path_factory.mktemp("bracket")
    assert cli.main(["reproduce", "bracket", "--effort", "reduced", "--out", str(out)]) == 0
    return out, json.loads((out / "bracket.json").read_text())


def test_files_and_report_state_the_comparison_with_numbers(bracket):
    out, data = bracket
    assert (out / "bracket.png").stat().st_size > 10_000
    md = (out / "bracket.md").read_text()
    for obj in ("disagreement", "saturation", "time"):
        o = data["objectives"][obj]
        verdict = "beats every random draw" if o["beats_random"] else None
        assert o["beats_random"] == (o["adversary"] > o["random"]["max"])
        assert f"| {obj} (" in md and (verdict is None or verdict in md)
        assert 0 <= o["random"]["reached_ci"][0] <= o["random"]["reached"] / o["random"]["seeds"] \
            <= o["random"]["reached_ci"][1] <= 1
        assert o["candidates"] > 0 and o["simulations"] >= o["candidates"]
    assert "not a proof" in md and "tight" not in md.lower()
    for obj in ("disagreement", "saturation", "time"):
        o = data["objectives"][obj]
        assert o["replay_identical"] and (out / o["saved"]).exists()
        from qcdos.adversary import load_schedule

        assert list(np.flatnonzero(load_schedule(out / o["saved"]))) == o["jammed"]


def test_certified_fraction_and_bits(bracket):
    _, data = bracket
    ex = paper_general()
    rep = analyze(ex.scenario)
    fr = data["rows"]["jammed_fraction"]
    # Any placement: J single-instant bursts, level 2J/steps, must satisfy both DoS conditions.
    J = fr["certified_any_placement"] * ex.steps
    assert 2 * J / ex.steps < rep.theorem1_bound and 2 * (J + 1) / ex.steps >= rep.theorem1_bound
    full = analyze(ex.scenario, ex.dos, C_x0=ex.C_x0, horizon=ex.horizon)
    assert data["rows"]["bits"]["theorem1_R_required"] == full.R_required
    assert data["rows"]["bits"]["theorem1_bits"] == math.ceil(math.log2(2 * full.R_required + 1))
    lo, hi = data["rows"]["gamma2"]["certified_interval"]
    assert full.rho_A < lo < hi


def test_measured_thresholds_carry_their_evidence(bracket):
    _, data = bracket
    ex = paper_general()
    steps = data["steps"]
    fr = data["rows"]["jammed_fraction"]
    for key in ("random", "unquantized_random"):
        at = fr[key]["at"]
        assert at["passes"] and at["p"] >= data["target"] and at["ci"][0] <= at["p"] <= at["ci"][1]
        if fr[key]["beyond"] is not None:
            assert not fr[key]["beyond"]["passes"] and fr[key]["beyond"]["J"] == at["J"] + 1
    # The adversary's failing neighbour is a real schedule: replayed, it does not reach consensus.
    adv = fr["adversarial"]
    assert adv["beyond"] is not None and adv["beyond"]["J"] == round(adv["value"] * steps) + 1
    mask = np.zeros(steps + 1, bool)
    mask[adv["beyond"]["jammed"]] = True
    assert mask.sum() <= adv["beyond"]["J"]
    s = qcdos.summarize(qcdos.simulate(ex.scenario, mask, steps, mode="shared"))
    assert not s["converged"]
    # Quantization costs tolerance: exact communication tolerates at least as much random DoS here.
    assert fr["unquantized_random"]["value"] >= fr["random"]["value"]
    b = data["rows"]["bits"]
    for key in ("random", "adversarial", "random_no_saturation", "adversarial_no_saturation"):
        assert b[key]["R"] is not None and b[key]["bits"] == math.ceil(math.log2(2 * b[key]["R"] + 1))
    assert b["data_rate_floor_bits_per_sample"] == pytest.approx(0.348, abs=1e-3)
    assert data["attacks"] > 0 and data["evaluations"]["R_adversarial"]


def test_forced_saturation_is_a_real_schedule(bracket):
    _, data = bracket
    ex = paper_general()
    sat = data["rows"]["jammed_fraction"]["forced_saturation"]
    assert sat["without_dos"]["successes"] == 0  # no DoS: no (resolved) saturation
    mask = np.zeros(data["steps"] + 1, bool)
    mask[sat["at"]["jammed"]] = True
    assert mask.sum() <= sat["adversary_jammed"]
    from qcdos.adversary import scores

    trace = qcdos.simulate(ex.scenario, mask, data["steps"], mode="shared")
    peak, _, d = scores("saturation", [trace], ex.scenario)
    assert d["overflows"][0] >= 1 and peak[0] == pytest.approx(sat["at"]["worst_peak"], rel=1e-12) and peak[0] > 1
