"""``qcdos study CONFIG.toml``: run a study, write the table, figures and a short report.

Registered by :mod:`qcdos.cli` (``register(subparsers)``); implemented here.
Exit codes as the other subcommands (1 configuration error, 2 matplotlib
missing) and 3 when the interruption hook stopped the study
(``QCDOS_STUDY_STOP_AFTER``, see :mod:`qcdos.study.runner`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

__all__ = ["register", "command", "write_report"]

_EPILOG = """\
Sweeps the grid of a study file (scenario parameters x DoS family parameters x
seeds, see docs/studies.md) with the batch simulator and writes into --out:
table.csv (one row per run), cells/ (one file per finished cell: a killed study
resumes there, a finished one reloads without rerunning), heatmap.png,
curves.png, thresholds.png, report.md and report.json.

examples:
  qcdos study examples/study_paper_general.toml --out study_paper_general/
  qcdos study big.toml --scheduler tcp://10.0.0.5:8786     # on a Dask cluster
"""


def register(sub) -> None:
    """Add the ``study`` subcommand to an argparse subparsers object."""
    s = sub.add_parser("study", help="sweep a study grid (table, heatmap, thresholds, report)",
                       description="Run (or resume) a study: a grid of scenario and DoS parameters x seeds.",
                       epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("config", type=Path, help="study file (TOML)")
    s.add_argument("--out", default=None, type=Path, help="study directory (default: ./<name>)")
    s.add_argument("--scheduler", default=None,
                   help="Dask scheduler address (e.g. tcp://host:8786); default: local C++ threads")
    s.add_argument("--threads", default=None, type=int, help="C++ worker threads for local runs")
    s.add_argument("--no-figure", action="store_true", help="skip the figures (no matplotlib needed)")
    s.add_argument("--no-thresholds", action="store_true", help="skip the threshold searches")
    s.set_defaults(handler=command)


def _fmt(v, spec=".4g"):
    if v is None:
        return "—"
    if isinstance(v, float):
        return "∞" if math.isinf(v) else format(v, spec)
    return str(v)


def _interval(e) -> str:
    return "—" if e is None else f"p = {e.p:.2f} ({e.successes}/{e.runs}), CI [{e.ci_low:.3f}, {e.ci_high:.3f}]"


def write_report(result, out: Path, figures: list) -> dict:
    """report.md and report.json of a finished study; returns the JSON-ready dict."""
    spec = result.spec
    cells = result.cells(spec.thresholds["confidence"])
    counts = result.table["outcome"].value_counts().to_dict()
    data = {"name": spec.name, "config_hash": spec.config_hash, "axes": {k: list(v) for k, v in spec.axes.items()},
            "seeds_per_cell": len(spec.seeds), "runs": int(len(result.table)), "steps": spec.steps,
            "verdict": spec.verdict, "family": spec.family, "outcomes": {k: int(v) for k, v in counts.items()},
            "consensus_fraction": float(result.table["consensus"].mean()),
            "thresholds": {k: t.to_dict() for k, t in result.thresholds.items()}, "figures": figures}
    lines = [f"# Study {spec.name}", "", spec.description, "",
             f"{len(cells)} cells × {len(spec.seeds)} seeds = {len(result.table)} runs of {spec.steps} instants "
             f"(mode {spec.mode}, {spec.dtype}); DoS family `{spec.family}`; verdict: converged when the "
             f"disagreement ratio at the last resolved instant is < {spec.verdict['threshold']:g}, diverged above "
             f"{spec.verdict['divergence']:g}, overflows {'allowed' if spec.verdict['allow_overflow'] else 'forbidden'}"
             " for consensus.", "",
             "Outcomes: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) + ".", ""]
    target = spec.thresholds["target"]
    conf = spec.thresholds["confidence"]
    if result.thresholds:
        lines += [f"## Thresholds (target consensus probability {target:g}, {conf:.0%} Clopper-Pearson intervals)", ""]
    for kind, t in result.thresholds.items():
        fixed = ", ".join(f"{k} = {_fmt(v)}" for k, v in t.fixed.items()) or "base scenario"
        c = t.certified
        if kind in ("fraction", "level"):
            name = "tolerable jammed fraction" if kind == "fraction" else "tolerable level Δ/τ_D + 1/T"
            lines.append(f"* **Measured {name}** ({fixed}): **{_fmt(t.value)}** — {_interval(t.at_threshold)}; "
                         f"next value {_fmt(t.beyond.value if t.beyond else None)}: {_interval(t.beyond)}.")
            lines.append(f"  Certified (Theorem 1 level < {_fmt(c['theorem1_level_bound'])}, Lemma 3 "
                         f"Δ/τ_D < {_fmt(c['lemma3_delta_over_tau_D_bound'])}, bursts of {c['burst']:g}): "
                         f"{_fmt(c.get(kind))}; the theorem additionally needs R ≥ R_required.")
        elif kind == "R":
            lines.append(f"* **Measured minimal R** ({fixed}): **{_fmt(t.value)}** "
                         f"({_fmt(c['measured_bits_per_component'])} bits per component, "
                         f"{_fmt(c['measured_bits_per_transmission'])} per transmission) — {_interval(t.at_threshold)}; "
                         f"R = {_fmt(t.beyond.value if t.beyond else None)}: {_interval(t.beyond)}.")
            lines.append(f"  Certified by Theorem 1: R ≥ {_fmt(c['R_required'])} ({_fmt(c['bits_required'])} bits); "
                         f"data-rate floor log2 ∏|λ_u(A)| = {_fmt(c['data_rate_floor_bits'])} bits per sample.")
        else:
            lines.append(f"* **Measured minimal γ2** ({fixed}): **{_fmt(t.value)}** (tolerance {_fmt(c['tol'])}) — "
                         f"{_interval(t.at_threshold)}; γ2 = {_fmt(t.beyond.value if t.beyond else None)}: "
                         f"{_interval(t.beyond)}.")
            lines.append(f"  Certified interval (Lemma 3 and Theorem 1, this DoS): ({_fmt(c['gamma2_min'])}, "
                         f"{_fmt(c['gamma2_max'])}); ρ(A) = {_fmt(c['rho_A'])}.")
        if t.note:
            lines.append(f"  Note: {t.note}.")
        lines.append(f"  {len(t.evaluations)} evaluations of {t.evaluations[0].runs if t.evaluations else 0} seeds; "
                     f"monotonicity {t.assumption}.")
    lines += ["", "Measured thresholds are estimates from the seeds drawn and the horizon simulated, not bounds.", ""]
    lines += ["## Cells", "", cells.to_markdown(index=False) if _has_tabulate() else cells.to_string(index=False), ""]
    lines += [f"![{f}]({f})" for f in figures]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    (out / "report.json").write_text(json.dumps(_clean(data), indent=2, default=_json_default, allow_nan=False)
                                     + "\n")
    return data


def _has_tabulate() -> bool:
    try:
        import tabulate  # noqa: F401
    except ImportError:
        return False
    return True


def _json_default(v):
    import numpy as np

    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(f"not JSON-serialisable: {type(v).__name__}")


def _clean(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def command(args) -> int:
    """Run the ``study`` subcommand; returns the exit code."""
    from .runner import StudyInterrupted, run_study
    from .spec import load_study

    spec = load_study(args.config)
    if not args.no_figure:
        from ..plot import figure_class

        figure_class()  # fail early (exit 2) when matplotlib is missing
    out = args.out or Path(spec.name)
    try:
        result = run_study(spec, out, scheduler=args.scheduler, threads=args.threads,
                           thresholds=not args.no_thresholds)
    except StudyInterrupted as exc:
        print(f"qcdos: study interrupted: {exc}; rerun to finish the missing cells", file=sys.stderr)
        return 3
    figures = []
    if not args.no_figure:
        from . import figures as figs

        makers = [("heatmap.png", lambda: figs.heatmap(result)), ("curves.png", lambda: figs.curves(result))]
        if result.thresholds:
            makers.append(("thresholds.png", lambda: figs.threshold_figure(result)))
        for name, make in makers:
            try:
                fig = make()
            except ValueError as exc:  # e.g. a heatmap of a study with one axis
                print(f"qcdos: {name} skipped: {exc}", file=sys.stderr)
                continue
            fig.savefig(out / name, dpi=130)
            figures.append(name)
    write_report(result, out, figures)
    print(f"{spec.name}: {len(result.table)} runs in {len(spec.cells())} cells ({result.computed} computed now, "
          f"the others reloaded); consensus in {result.table['consensus'].mean():.1%} of the runs")
    for kind, t in result.thresholds.items():
        at = t.at_threshold
        ci = "" if at is None else f", p = {at.p:.2f} CI [{at.ci_low:.3f}, {at.ci_high:.3f}]"
        print(f"  measured {kind} threshold: {_fmt(t.value)}{ci}")
    print(f"wrote table.csv, {', '.join(figures + ['report.md', 'report.json'])} to {out}")
    return 0
