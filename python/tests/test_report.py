"""``qcdos reproduce``'s report: the paper-vs-computed table, the explanation, report.html, formats."""

import json
import re
from pathlib import Path

import pytest

from qcdos import cli, examples, paper
from qcdos.errors import ConfigError

pytest.importorskip("matplotlib")

DOCS = Path(__file__).resolve().parents[2] / "docs"

# Every number Section IV prints (the paper's text, figure captions aside, which print none).
PRINTED = {
    "general": {"4", "[[1.1162, 0.1109], [0.2218, 1.1162]]", "[[0.1052, 0.0053], [0, 0.1052]]", "[1, 2]", "0.1",
                "diag(4.2, 4.2)", "10", "1.9", "15", "0.6667", "0.19", "0.15", "0.34", "0.8146", "1.2731",
                "1.1070", "1.0607", "0.85", "1.4", "[0.2757, 0.2134]ᵀ", "0.81", "0.9583", "0.3257", "301920",
                "[−5, 5]", "about 0.4"},
    "scalar": {"1.1", "1", "4", "0.44", "0.1", "0.66", "0.67", "1.0962", "183890", "0.8134", "25", "20.5", "28",
               "0.8929", "1.2195", "0.9320", "[−19, 19]", "4.0333", "0.2037"},
}


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert cli.main(["reproduce", "all", "--out", str(out), "--dpi", "72"]) == 0
    return out, json.loads((out / "report.json").read_text())


def _github_slug(heading: str) -> str:
    """The anchor GitHub (and MyST's heading anchors) give a Markdown heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors(path: Path) -> set:
    return {_github_slug(m.group(1)) for m in re.finditer(r"^#+ (.+)$", path.read_text(), re.M)}


def test_every_printed_number_has_a_row(reproduced):
    _, rep = reproduced
    for key, printed in PRINTED.items():
        rows = rep[key]["paper_comparison"]
        assert printed <= {r["paper"] for r in rows}, printed - {r["paper"] for r in rows}
        for r in rows:
            assert set(r) == {"quantity", "symbol", "equation", "paper", "computed", "shown", "verdict", "reason",
                              "docs"}
            assert r["verdict"] in paper.VERDICTS
            if r["verdict"] == "match":
                assert r["reason"] == "" and r["docs"] == ""
            else:
                assert r["reason"]


def test_verdicts_follow_the_printed_precision(reproduced):
    _, rep = reproduced
    for key in PRINTED:
        for r in rep[key]["paper_comparison"]:
            if isinstance(r["computed"], float) and re.fullmatch(r"[0-9.]+", r["paper"]):
                assert r["verdict"] == paper.verdict_at_precision(r["paper"], r["computed"])
    rows = {(r["symbol"], r["paper"]): r for r in rep["general"]["paper_comparison"]}
    assert rows["ρ(A)", "1.2731"]["verdict"] == "rounding"
    assert rows["ρ(J)", "0.8146"]["verdict"] == "match"
    lemma3 = rows["−ln γ0 / ln(C_A C_J)", "0.3257"]
    assert lemma3["verdict"] == "differs" and lemma3["computed"] == pytest.approx(0.2651, abs=5e-5)
    assert "0.2652" in lemma3["reason"]  # the printed constants in the printed formula
    assert rows["−ln γ1 / (ln γ2 − ln γ1)", "0.3257"]["verdict"] == "match"
    r1 = rows["(2R+1)σ ≥", "301920"]
    assert r1["verdict"] == "differs" and r1["computed"] == rep["general"]["design"]["quantizer_rhs"]
    assert rows["Δ/τ_D + 1/T ≈ 0.4", "about 0.4"]["verdict"] == "differs"
    srows = {r["quantity"]: r for r in rep["scalar"]["paper_comparison"]}
    fig2 = srows["|δ_i(k)| → 0: consensus (Fig. 2)"]
    assert fig2["verdict"] == "differs" and "0.832" in fig2["reason"] and "0.8134" in fig2["reason"]
    assert srows["quantizer range Prop. 2 asks for"]["computed"] is None
    assert srows["zoom-out factor of the earlier IFAC paper"]["verdict"] == "not computed"


def test_docs_links_point_at_existing_sections(reproduced):
    _, rep = reproduced
    links = {r["docs"] for key in PRINTED for r in rep[key]["paper_comparison"] if r["docs"]}
    assert links
    for link in links:
        path, anchor = link.split("#")
        assert anchor in _anchors(DOCS.parent / path), link


def test_report_md_and_html(reproduced):
    out, rep = reproduced
    md = (out / "report.md").read_text()
    assert "## Paper vs computed" in md
    assert md.count("| quantity | symbol | equation | paper | qcdos | verdict | reason |") == 2
    # the scalar verdict is explained in the report itself, with the computed numbers
    why = rep["scalar"]["explanation"]
    assert "208 of 250" in why and "0.8134" in why and "no quantizer could give consensus" in why
    assert f"**Why.** {why}" in md
    html = (out / "report.html").read_text()
    assert html.startswith("<!DOCTYPE html>") and html.count("data:image/png;base64,") == 2
    assert html.count('<td class="differs">') == sum(
        r["verdict"] == "differs" for k in PRINTED for r in rep[k]["paper_comparison"])


def test_reproduce_writes_the_chosen_format(tmp_path):
    assert cli.main(["reproduce", "scalar", "--out", str(tmp_path), "--format", "svg"]) == 0
    assert (tmp_path / "paper_scalar.svg").read_bytes().startswith(b"<?xml")
    assert not (tmp_path / "paper_scalar.png").exists()
    assert "data:image/svg+xml;base64," in (tmp_path / "report.html").read_text()
    assert "paper_scalar.svg" in (tmp_path / "report.md").read_text()


def test_png_dpi_is_honoured(reproduced):
    import struct

    out, _ = reproduced  # written with --dpi 72; the figures are 7.5 in wide
    width = struct.unpack(">I", (out / "paper_scalar.png").read_bytes()[16:20])[0]
    assert width == pytest.approx(7.5 * 72, abs=2)


@pytest.mark.parametrize("dpi", ["0", "-5", "lots", "1e9"])
def test_bad_dpi_is_refused(dpi, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["reproduce", "scalar", "--dpi", dpi])
    assert exc.value.code == 2
    assert "--dpi" in capsys.readouterr().err


def test_verdict_at_precision():
    assert paper.verdict_at_precision("0.8146", 0.814575) == "match"
    assert paper.verdict_at_precision("1.2731", 1.273036) == "rounding"
    assert paper.verdict_at_precision("0.3257", 0.265138) == "differs"
    assert paper.verdict_at_precision("0.15", 0.15000000000000002) == "match"
    assert paper.verdict_at_precision("301920", 18624.46) == "differs"
    assert paper.verdict_at_precision("0.9320", 0.93200000000005) == "match"
    assert paper.verdict_at_precision("0.66", None) == "differs"
    assert paper.verdict_at_precision("0.66", float("nan")) == "differs"
    assert paper.printed_precision("1.1070") == 4 and paper.printed_precision("183890") == 0


def test_rows_are_computed_from_the_example():
    """An example that departs from the paper gets rows that say so."""
    from qcdos.report import run_example

    ex = examples.paper_general()
    changed = type(ex)(**{**ex.__dict__, "scenario": ex.scenario.replace(R=4, gamma2=1.5)})
    trace, rep, _ = run_example(changed)
    rows = {r["quantity"]: r for r in paper.compare("general", changed, trace, rep)}
    assert rows["quantization range used"]["verdict"] == "differs"
    assert rows["zoom-out factor"]["verdict"] == "differs"
    assert rows["DoS bound for consensus"]["verdict"] == "differs"  # −ln 0.85 / (ln 1.5 − ln 0.85)
    assert rows["consensus spectral radius"]["verdict"] == "match"  # the same A, B, K, graph
    assert rows["δ diverges when the DoS level is raised"]["verdict"] == "not computed"  # no sweep given
    with pytest.raises(ConfigError, match="key"):
        paper.compare("third", changed, trace, rep)


def test_run_writes_the_chosen_format_and_html(tmp_path):
    toml = Path(__file__).resolve().parents[2] / "examples" / "paper_general_strong_dos.toml"
    assert cli.main(["run", str(toml), "--out", str(tmp_path), "--format", "pdf"]) == 0
    assert (tmp_path / "paper_general_strong_dos.pdf").read_bytes().startswith(b"%PDF")
    html = (tmp_path / "report.html").read_text()
    # a PDF cannot be inlined: the page links it; no paper table for a scenario that is not the paper's
    assert 'type="application/pdf"' in html and "Paper vs computed" not in html
    rep = json.loads((tmp_path / "report.json").read_text())["paper_general_strong_dos"]
    assert "paper_comparison" not in rep and rep["explanation"].startswith("The DoS jammed ")


def test_figure_titles_are_sentences_for_people():
    from qcdos.config import load_config
    from qcdos.report import figure_title, run_example

    ex = examples.paper_scalar()
    _, rep, _ = run_example(ex)
    title = figure_title(ex, rep)
    assert title.startswith("Scalar example of the paper (Sec. IV): 4 agents, 1 state each; DoS: 28 bursts")
    assert "consensus fails" in title and "_" not in title
    toml = load_config(Path(__file__).resolve().parents[2] / "examples" / "paper_general_strong_dos.toml")
    _, rep, _ = run_example(toml)
    assert figure_title(toml, rep).startswith("The general example under stronger DoS: 4 agents")
