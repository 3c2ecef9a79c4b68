"""The ``qcdos`` command line: reproduce the paper, run or design a TOML scenario.

Exit codes: 0 success, 1 an error (a configuration error names the file, the
key and what was expected; an unreadable file or an unusable output directory
names the path), 2 matplotlib missing (``pip install "qcdos[plot]"``). Errors
are one ``qcdos: error: ...`` line on stderr, never a traceback.

Output files are confined to ``--out``: the scenario's ``name`` must be a
plain file name (the loader refuses ``/``, ``\\``, ``..``, control
characters), and ``--out`` is created and checked to be a writable directory
before anything is simulated.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .errors import ConfigError, QcdosError

__all__ = ["main", "build_parser"]

_MAIN_EPILOG = """\
examples:
  qcdos reproduce all --out results/        # the paper's Fig. 1 and Fig. 2, report.md/.json/.html
  qcdos run examples/ring_double_integrator.toml --out ring/
  qcdos design examples/paper_general.toml  # the design calculator's table

Scenario files: see examples/*.toml and docs/reproduce.md.
"""

_REPRODUCE_EPILOG = """\
Simulates the two numerical examples of the paper's Section IV (qcdos.examples),
writes <out>/paper_general.<format> (Fig. 1: delta_i^1, delta_i^2, theta, Q^_i with
DoS shaded), <out>/paper_scalar.<format> (Fig. 2: |delta_i|, theta, Q^_i), and
report.md, report.json and report.html (figures inline): every number the paper's
Section IV prints beside the computed one with a verdict, then per example the DoS
statistics, measured outcome, design numbers and why the run ends as it does.

`qcdos reproduce bracket` (also part of `all`) writes bracket.md, bracket.json and
bracket.<format>: the general example's tolerable DoS, bits and gamma2, certified
(Lemma 3 / Theorem 1) beside random DoS, the adversarial search and the unquantized
baseline (docs/adversary.md; --effort reduced|default|full).

example:
  qcdos reproduce all --out results/ --seed 0 --format svg
  qcdos reproduce bracket --out bracket/ --effort full
"""

_RUN_EPILOG = """\
Simulates the scenario of a TOML file (matrices, graph as edge list or Laplacian,
gains, quantizer, zoom, DoS as intervals, random/periodic generator or mask) and
writes <out>/<name>.npz (qcdos.Trace.to_npz), <out>/<name>.<format>, report.md,
report.json and report.html.

example:
  qcdos run examples/paper_general_strong_dos.toml --out strong/ --format pdf
"""

_ATTACK_EPILOG = """\
Searches for the worst admissible DoS schedule of an attack file (a scenario file,
a [budget]: jammed fraction or the paper's eta, tau_D, kappa, T, and an [attack]
objective: disagreement, saturation or time): periodic families exhaustively, then an
evolutionary search on the batch simulator; compares it with random DoS at the same
budget, saves worst.toml / worst.npz, replays it and writes report.md / report.json.
A search, not a proof (docs/adversary.md).

example:
  qcdos attack examples/attack_paper_general.toml --out attack/
"""

_DESIGN_EPILOG = """\
Prints qcdos.design.analyze for the scenario and DoS of a TOML file: spectral
radii, transient constants, the DoS bounds of Lemma 3 / Theorem 1 (or Prop. 2 for
scalar agents), the quantizer range Theorem 1 requires, and every violated condition.

example:
  qcdos design examples/paper_scalar.toml
  qcdos design examples/paper_general.toml --json
"""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="qcdos",
        description="Dynamic quantized consensus of multi-agent systems under DoS: reproduce the paper's "
                    "Section IV, simulate a TOML scenario, or print its design report.",
        epilog=_MAIN_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    r = sub.add_parser("reproduce", help="reproduce the paper's numerical examples (figures + report)",
                       description="Reproduce the paper's Section IV examples.", epilog=_REPRODUCE_EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("which", nargs="?", default="all", choices=["general", "scalar", "bracket", "all"],
                   help="which example, or the bracket of certified vs measured DoS tolerance (qcdos.adversary); "
                        "all: the two examples and the bracket (default: all)")
    r.add_argument("--effort", default="default", choices=["reduced", "default", "full"],
                   help="search effort of the bracket (default: %(default)s; full: see docs/adversary.md)")
    r.add_argument("--out", default="qcdos-reproduce", type=Path, help="output directory (default: %(default)s)")
    r.add_argument("--seed", default=0, type=int, help="seed of the random DoS generator (default: 0)")
    _figure_options(r)

    q = sub.add_parser("run", help="simulate a TOML scenario (trace, figure, report)",
                       description="Simulate a TOML scenario file.", epilog=_RUN_EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    q.add_argument("config", type=Path, help="scenario file (TOML)")
    q.add_argument("--out", default=None, type=Path, help="output directory (default: ./<name>)")
    q.add_argument("--no-figure", action="store_true", help="skip the figure (no matplotlib needed)")
    _figure_options(q)

    d = sub.add_parser("design", help="print the design report of a TOML scenario",
                       description="Print the design calculator's report for a TOML scenario.",
                       epilog=_DESIGN_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    d.add_argument("config", type=Path, help="scenario file (TOML)")
    d.add_argument("--json", action="store_true", help="print JSON instead of the table")

    a = sub.add_parser("attack", help="search for the worst DoS schedule within a budget (qcdos.adversary)",
                       description="Adversarial DoS search for an attack file.", epilog=_ATTACK_EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    a.add_argument("config", type=Path, help="attack file (TOML)")
    a.add_argument("--out", default=None, type=Path, help="output directory (default: ./<name>)")

    from .study.cli import register as register_study  # implemented in qcdos.study

    register_study(sub)
    return p


def _figure_options(parser):
    parser.add_argument("--format", default="png", choices=["png", "svg", "pdf"], dest="figure_format",
                        help="figure file format (default: %(default)s)")
    parser.add_argument("--dpi", default=200, type=_positive_dpi,
                        help="resolution of PNG figures in dots per inch (default: %(default)s)")


def _positive_dpi(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not 10 <= value <= 2400:
        raise argparse.ArgumentTypeError(f"must be between 10 and 2400, got {text}")
    return value


def package_version() -> str:
    """The installed distribution's version (``importlib.metadata``), else ``qcdos.__version__``."""
    from importlib import metadata

    try:
        return metadata.version("qcdos")
    except metadata.PackageNotFoundError:  # run from a source tree (PYTHONPATH=python)
        from . import __version__

        return __version__


def _prepare_out(out: Path) -> Path:
    """Create ``out`` and check that files can be written in it, before any work is done.

    A write probe (not ``os.access``) decides, so that read-only file systems and
    ACLs are caught as they would be at the end of a long run.

    Raises
    ------
    ConfigError
        ``"--out"``: the path exists as a file, cannot be created or is not writable.
    """
    import tempfile

    try:
        if out.exists() and not out.is_dir():
            raise ConfigError("--out", f"{out}: exists and is not a directory")
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the path
        if isinstance(exc, ConfigError):
            raise
        reason = getattr(exc, "strerror", None) or exc
        raise ConfigError("--out", f"{out}: not a writable directory ({reason})") from None
    return out


def _inside(out: Path, filename: str) -> Path:
    """``out / filename``, refusing anything that would resolve outside ``out``.

    The loader already refuses names with separators or ``..``; this is the
    check at the point of writing, whatever built the name.
    """
    path = out / filename
    if Path(filename).name != filename or not path.resolve().is_relative_to(out.resolve()):
        raise ConfigError("name", f"output file {filename!r} would be written outside --out {out}")
    return path


def _progress(items, desc):
    from tqdm import tqdm

    return tqdm(items, desc=desc, disable=not sys.stderr.isatty(), leave=False)


def _save(fig, path: Path, args):
    fig.savefig(path, dpi=args.dpi, format=args.figure_format)


def _write_reports(out: Path, reports: dict, figures: dict, title: str):
    from .report import dump_json, to_html, to_markdown

    (out / "report.json").write_text(dump_json(reports) + "\n")
    (out / "report.md").write_text(to_markdown(reports, figures, title) + "\n")
    (out / "report.html").write_text(to_html(reports, figures, title, directory=out) + "\n")


def _cmd_reproduce(args) -> int:
    from . import examples, paper, plot
    from .report import figure_title, run_example

    makers = {"general": (examples.paper_general, plot.figure_general),
              "scalar": (examples.paper_scalar, plot.figure_scalar)}
    keys = ["general", "scalar"] if args.which == "all" else [args.which]
    plot.figure_class()  # fail early (exit 2) when matplotlib is missing
    out = _prepare_out(args.out)
    if args.which in ("bracket", "all"):
        from .adversary.bracket import write_bracket

        data = write_bracket(out, effort=args.effort, figure_format=args.figure_format, dpi=args.dpi)
        frac = data["rows"]["jammed_fraction"]
        print(f"bracket: tolerable jammed fraction certified {frac['certified_any_placement']:g} (any placement), "
              f"random {frac['random']['value']}, adversary {frac['adversarial']['value']}, unquantized random "
              f"{frac['unquantized_random']['value']} ({data['attacks']} attacks, {data['seconds']:.0f} s); "
              f"wrote bracket.md, bracket.json, bracket.{args.figure_format} to {out}")
        if args.which == "bracket":
            return 0
    reports, figures = {}, {}
    for key in _progress(keys, "examples"):
        make, fig_fn = makers[key]
        ex = make(seed=args.seed)
        trace, rep, _ = run_example(ex)
        sweep = paper.level_sweep(ex, **paper.DIVERGENCE_LEVEL) if key == "general" else None
        rep["paper_comparison"] = paper.compare(key, ex, trace, rep, sweep)
        fig = fig_fn(trace, ex.scenario, ex.dos, title=figure_title(ex, rep))
        name = f"{ex.name}.{args.figure_format}"
        _save(fig, out / name, args)
        reports[key] = rep
        figures[key] = [name]
    _write_reports(out, reports, figures, "qcdos: reproduction of the paper's Section IV")
    for key, rep in reports.items():
        print(f"{key}: " + " ".join(rep["verdict"][:1]))
    print(f"wrote {', '.join(f for fs in figures.values() for f in fs)}, report.md, report.json, report.html "
          f"to {out}")
    return 0


def _cmd_run(args) -> int:
    from .config import load_config
    from .report import figure_title, run_example

    ex = load_config(args.config)
    if not args.no_figure:
        from . import plot

        plot.figure_class()
    out = _prepare_out(args.out or Path(ex.name))
    npz_path = _inside(out, f"{ex.name}.npz")
    stages = ["simulate", "trace"] + ([] if args.no_figure else ["figure"]) + ["report"]
    figures = []
    trace = rep = None
    for stage in _progress(stages, ex.name):
        if stage == "simulate":
            trace, rep, _ = run_example(ex)
        elif stage == "trace":
            trace.to_npz(npz_path)
        elif stage == "figure":
            from . import plot

            fig_path = _inside(out, f"{ex.name}.{args.figure_format}")
            _save(plot.figure_run(trace, ex.scenario, ex.dos, title=figure_title(ex, rep)), fig_path, args)
            figures.append(fig_path.name)
        else:
            _write_reports(out, {ex.name: rep}, {ex.name: figures}, f"qcdos run: {args.config}")
    for line in rep["verdict"]:
        print(line)
    print(f"wrote {ex.name}.npz{', ' + figures[0] if figures else ''}, report.md, report.json, report.html "
          f"to {out}")
    return 0


def _cmd_attack(args) -> int:
    from .adversary.files import load_attack, run_attack_file

    spec = load_attack(args.config)
    out = _prepare_out(args.out or Path(spec.name))
    data = run_attack_file(args.config, out)
    a, r = data["attack"], data["attack"]["random"]
    print(f"{spec.name}: worst {a['objective']} score {a['score']:.6g} ({len(a['jammed'])} jammed instants, "
          f"{a['candidates']} schedules scored in {a['seconds']:.1f} s); random DoS at the same budget: "
          f"max {r['max']:.6g}, mean {r['mean']:.6g} over {r['seeds']} seeds")
    print(f"wrote worst.toml, worst.npz (replayed identically: {data['replay_identical']}), report.md, "
          f"report.json to {out}")
    return 0


def _cmd_design(args) -> int:
    from .config import load_config
    from .design import analyze

    ex = load_config(args.config)
    rep = analyze(ex.scenario, ex.dos, C_x0=ex.C_x0, horizon=ex.horizon)
    print(rep.to_json(indent=2) if args.json else rep.to_table())
    return 0


def main(argv=None) -> int:
    """Entry point of the ``qcdos`` console script; returns the exit code."""
    from .plot import PlotUnavailableError

    args = build_parser().parse_args(argv)
    try:
        return {"reproduce": _cmd_reproduce, "run": _cmd_run, "design": _cmd_design, "attack": _cmd_attack,
                "study": lambda a: a.handler(a)}[args.command](args)
    except PlotUnavailableError as exc:
        print(f"qcdos: {exc}", file=sys.stderr)
        return 2
    except ConfigError as exc:
        print(f"qcdos: error: {exc}", file=sys.stderr)
        return 1
    except QcdosError as exc:
        print(f"qcdos: error: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        # `qcdos design x.toml | head`: the reader left; exit quietly like other Unix tools.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:  # writing an output file failed (disk full, removed directory...)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"qcdos: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except MemoryError:
        # The sizes are estimated and refused before allocating (qcdos.limits);
        # this is the last resort when the machine has less free memory than the limit.
        print("qcdos: error: out of memory (lower the size of the run, or QCDOS_MAX_MEMORY)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
