"""Traces stored before the simulator's restructuring, rerun bit for bit."""

import pytest

import qcdos
from golden_cases import CASES, GOLDEN


@pytest.mark.parametrize("name", sorted(CASES))
def test_trace_equals_stored(name):
    loss, make = CASES[name]
    stored = qcdos.Trace.from_npz(GOLDEN / f"{name}.npz")
    trace = make()
    assert trace.equals(stored), f"{name}: trace differs from the stored one"


def test_every_case_is_stored():
    stored = {p.stem for p in GOLDEN.glob("*.npz")}
    assert stored == set(CASES)
