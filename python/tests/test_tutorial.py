"""docs/tutorial.md runs, block by block, and what its prose claims holds."""

import contextlib
import io
import os
import pathlib
import re

import pytest

TUTORIAL = pathlib.Path(__file__).resolve().parents[2] / "docs" / "tutorial.md"


@pytest.fixture(scope="module")
def tutorial(tmp_path_factory):
    pytest.importorskip("matplotlib")
    blocks = re.findall(r"```python\n(.*?)```", TUTORIAL.read_text(), re.S)
    assert len(blocks) >= 6  # agents, design, DoS, simulation, figure, study (+ replace)
    cwd = tmp_path_factory.mktemp("tutorial")
    namespace: dict = {}
    printed = []
    previous = os.getcwd()
    os.chdir(cwd)  # the tutorial saves its figure to the working directory
    try:
        for i, block in enumerate(blocks):
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                exec(compile(block, f"{TUTORIAL.name}[block {i}]", "exec"), namespace)  # noqa: S102 - our docs
            printed.append(out.getvalue())
    finally:
        os.chdir(previous)
    return namespace, printed, cwd


def test_every_block_runs_and_prints(tutorial):
    _, printed, _ = tutorial
    assert all(p.strip() for i, p in enumerate(printed) if i != 0 and i != 4)  # setup and figure print nothing


def test_design_claims(tutorial):
    ns, _, _ = tutorial
    free = ns["free"]
    assert free["rho_J"] < ns["scenario"].gamma1 < 1 < free["rho_A"] < ns["scenario"].gamma2
    assert free["rho_observer"] <= 0.6 + 1e-9
    # "the sufficient condition fails for this mild DoS, and report.violations names dos_frequency"
    assert "dos_frequency" in [a for a, _ in ns["report"].violations]


def test_simulation_claims(tutorial):
    ns, _, cwd = tutorial
    # "The disagreement falls below 1 % of its start although the paper's condition failed"
    assert ns["ratio"] < 1e-2
    assert (cwd / "tutorial.png").stat().st_size > 20_000
    assert (cwd / "tutorial.svg").read_bytes().startswith(b"<?xml")


def test_study_claims(tutorial):
    ns, printed, _ = tutorial
    assert printed[5].count("level ") == 2
    # the stronger attack does worse than the mild one
    _, mild = ns["study"](10, 2.0, runs=10)
    _, strong = ns["study"](40, 8.0, runs=10)
    assert mild["consensus"].mean() > strong["consensus"].mean()
    # "a smaller quantizer range would cost ... more saturation"
    assert (ns["summary_small"]["overflow_count"] > 0).sum() > (ns["summary_full"]["overflow_count"] > 0).sum()


def test_plotting_page_example_runs(tmp_path, monkeypatch):
    """docs/plotting.md's example writes the figure it says it writes."""
    pytest.importorskip("matplotlib")
    page = TUTORIAL.with_name("plotting.md")
    blocks = re.findall(r"```python\n(.*?)```", page.read_text(), re.S)
    assert blocks
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for i, block in enumerate(blocks):
        exec(compile(block, f"{page.name}[block {i}]", "exec"), namespace)  # noqa: S102 - our docs
    assert (tmp_path / "general.png").stat().st_size > 20_000
