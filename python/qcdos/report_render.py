"""The report dicts of :mod:`qcdos.report` as pages and titles.

:func:`to_markdown` writes ``report.md`` (the paper-vs-computed tables, then
one section per run), :func:`to_html` the same content as one self-contained
``report.html`` (figures inline), :func:`dump_json` the strict JSON of
``report.json``, and :func:`figure_title` the human title of a run's figure.
They read the dicts :func:`qcdos.report.build_report` makes and compute
nothing themselves; import them from :mod:`qcdos.report`, which re-exports
them.
"""

from __future__ import annotations

import json

from ._util import format_number, json_value

__all__ = ["to_markdown", "to_html", "dump_json", "figure_title"]

_SECTIONS = ("dos", "outcome", "unquantized", "design", "choices")
_SKIP = ("intervals", "conditions", "violations", "unmet_prerequisites", "x0", "dos_spec", "overflow_instants")


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list) and len(v) > 8:
        return f"[{len(v)} values]"
    return str(v)


def _comparison_counts(rows) -> str:
    from .paper import VERDICTS

    counts = {v: sum(r["verdict"] == v for r in rows) for v in VERDICTS}
    return ", ".join(f"{n} {v}" for v, n in counts.items() if n)


def _md_cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _comparison_markdown(key, rep) -> list[str]:
    rows = rep["paper_comparison"]
    lines = [f"### {rep['name']} ({_comparison_counts(rows)})", "",
             "| quantity | symbol | equation | paper | qcdos | verdict | reason |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        reason = r["reason"] + (f" (see [{r['docs']}]({r['docs']}))" if r["docs"] else "")
        lines.append("| " + " | ".join(_md_cell(c) for c in (r["quantity"], r["symbol"], r["equation"], r["paper"],
                                                              r["shown"], f"**{r['verdict']}**", reason)) + " |")
    return lines + [""]


def to_markdown(reports: dict, figures: dict | None = None, title="qcdos report") -> str:
    """``report.md``: the paper-vs-computed tables, then one section per run.

    Parameters
    ----------
    reports : dict
        Run reports (:func:`build_report`) by key; those with a
        ``paper_comparison`` get a row table at the top.
    figures : dict, optional
        Figure file names per key, linked in the run's section.
    title : str
        The page title.

    Returns
    -------
    str
        Markdown text.
    """
    lines = [f"# {title}", ""]
    compared = {k: r for k, r in reports.items() if r.get("paper_comparison")}
    if compared:
        lines += ["## Paper vs computed", "",
                  "Every number the paper's Section IV prints, beside what qcdos computes. A number with d "
                  "decimals is a *match* when the computed value rounds to it, *rounding* when it is within one "
                  "unit of the last printed place, *differs* otherwise; printed inputs match when the example "
                  "uses exactly them, printed claims when the run shows them. The docs sections named (paths "
                  "in the qcdos repository) give the details.", ""]
        for key, rep in compared.items():
            lines += _comparison_markdown(key, rep)
    for key, rep in reports.items():
        lines += [f"## {key}: {rep['name']}", "", rep.get("description", ""), ""]
        for fig in (figures or {}).get(key, []):
            lines += [f"![{fig}]({fig})", ""]
        lines += [f"- {s}" for s in rep["verdict"]] + [""]
        if rep.get("explanation"):
            lines += [f"**Why.** {rep['explanation']}", ""]
        for sect in _SECTIONS:
            body = rep.get(sect, {})
            lines += [f"### {sect}", "", "| key | value |", "|---|---|"]
            for k, v in body.items():
                if k in _SKIP:
                    continue
                lines.append(f"| {k} | {_fmt(v)} |")
            if sect == "design":
                for k, v in body.get("conditions", {}).items():
                    unmet = body.get("unmet_prerequisites", {}).get(k) if v else None
                    shown = f"inequality holds, NOT established: {'; '.join(unmet)}" if unmet else v
                    lines.append(f"| condition: {k} | {shown} |")
                for a, m in body.get("violations", []):
                    lines.append(f"| violation [{a}] | {m} |")
            if sect == "choices":
                lines.append(f"| x0 | {body.get('x0')} |")
                lines.append(f"| dos_spec | {body.get('dos_spec')} |")
            lines.append("")
    return "\n".join(lines)


_HTML_STYLE = """
body { font-family: Georgia, 'Times New Roman', serif; max-width: 72rem; margin: 2rem auto; padding: 0 1rem;
       color: #222; line-height: 1.4; }
table { border-collapse: collapse; margin: 0.5rem 0 1.5rem; font-size: 0.9rem; }
th, td { border: 1px solid #ccc; padding: 0.25rem 0.5rem; text-align: left; vertical-align: top; }
th { background: #f2f2f2; }
td.match { background: #e6f4e6; } td.rounding { background: #fff6d6; }
td.differs { background: #fde2e2; } td.not-computed { background: #eee; }
img, object { max-width: 100%; border: 1px solid #ddd; }
code { font-size: 0.9em; }
"""


def _figure_html(name: str, directory) -> str:
    """A figure inline: PNG and SVG embedded as data URIs, PDF as an object linking the file."""
    import base64
    import html
    from pathlib import Path

    esc = html.escape(name)
    suffix = Path(name).suffix.lower()
    path = Path(directory) / name if directory is not None else None
    if path is not None and path.exists() and suffix in (".png", ".svg"):
        mime = "image/png" if suffix == ".png" else "image/svg+xml"
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        return f'<figure><img alt="{esc}" src="data:{mime};base64,{data}"><figcaption>{esc}</figcaption></figure>'
    if suffix == ".pdf":
        return (f'<figure><object data="{esc}" type="application/pdf" width="100%" height="900">'
                f'<a href="{esc}">{esc}</a></object><figcaption>{esc}</figcaption></figure>')
    return f'<figure><img alt="{esc}" src="{esc}"><figcaption>{esc}</figcaption></figure>'


def to_html(reports: dict, figures: dict | None = None, title="qcdos report", directory=None) -> str:
    """``report.html``: the content of :func:`to_markdown` as one self-contained page, figures inline.

    Parameters
    ----------
    reports, figures, title
        As in :func:`to_markdown`.
    directory : path-like, optional
        Where the figure files are; PNG and SVG figures found there are
        embedded in the page (data URIs), PDF figures are linked.

    Returns
    -------
    str
        An HTML5 document.
    """
    import html

    e = html.escape
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">', f"<title>{e(title)}</title>",
             f"<style>{_HTML_STYLE}</style></head><body>", f"<h1>{e(title)}</h1>"]
    compared = {k: r for k, r in reports.items() if r.get("paper_comparison")}
    if compared:
        parts += ["<h2>Paper vs computed</h2>",
                  "<p>Every number the paper's Section IV prints, beside what qcdos computes; verdicts compare at "
                  "the printed precision (<em>match</em>: rounds to the printed value, <em>rounding</em>: within "
                  "one unit of its last place, <em>differs</em>: further off).</p>"]
        for key, rep in compared.items():
            rows = rep["paper_comparison"]
            parts += [f"<h3>{e(rep['name'])} ({e(_comparison_counts(rows))})</h3>", "<table>",
                      "<tr><th>quantity</th><th>symbol</th><th>equation</th><th>paper</th><th>qcdos</th>"
                      "<th>verdict</th><th>reason</th></tr>"]
            for r in rows:
                cls = r["verdict"].replace(" ", "-")
                link = f' (see <a href="{e(r["docs"])}">{e(r["docs"])}</a>)' if r["docs"] else ""
                parts.append("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in (
                    r["quantity"], r["symbol"], r["equation"], r["paper"], r["shown"]))
                    + f'<td class="{cls}">{e(r["verdict"])}</td><td>{e(r["reason"])}{link}</td></tr>')
            parts.append("</table>")
    for key, rep in reports.items():
        parts += [f"<h2>{e(key)}: {e(rep['name'])}</h2>", f"<p>{e(rep.get('description', ''))}</p>"]
        parts += [_figure_html(f, directory) for f in (figures or {}).get(key, [])]
        parts += ["<ul>"] + [f"<li>{e(s)}</li>" for s in rep["verdict"]] + ["</ul>"]
        if rep.get("explanation"):
            parts.append(f"<p><strong>Why.</strong> {e(rep['explanation'])}</p>")
        for sect in _SECTIONS:
            body = rep.get(sect, {})
            parts += [f"<h3>{e(sect)}</h3>", "<table><tr><th>key</th><th>value</th></tr>"]
            parts += [f"<tr><td>{e(k)}</td><td>{e(_fmt(v))}</td></tr>" for k, v in body.items() if k not in _SKIP]
            if sect == "design":
                parts += [f"<tr><td>condition: {e(k)}</td><td>{e(str(v))}</td></tr>"
                          for k, v in body.get("conditions", {}).items()]
                parts += [f"<tr><td>violation [{e(a)}]</td><td>{e(m)}</td></tr>" for a, m in body.get("violations", [])]
            parts.append("</table>")
    parts.append("</body></html>")
    return "\n".join(parts)


_HUMAN_NAMES = {"paper_general": "General example of the paper (Sec. IV)",
                "paper_scalar": "Scalar example of the paper (Sec. IV)"}


def _short_description(example, limit: int = 70) -> str:
    """The head of the example's description (before its first ': ' or ', '), if short enough."""
    text = " ".join(str(getattr(example, "description", "") or "").split())
    for sep in (": ", ", "):
        text = text.split(sep, 1)[0]
    return text if 0 < len(text) <= limit else ""


def figure_title(example, rep) -> str:
    """A human title for a run's figure: what was run, the DoS and the outcome.

    Parameters
    ----------
    example : Example
        The run's example (its ``name`` and scenario).
    rep : dict
        Its report (:func:`build_report`).

    Returns
    -------
    str
        One sentence; the figure functions wrap it to the figure's width.
    """
    o, d = rep["outcome"], rep["dos"]
    name = _HUMAN_NAMES.get(example.name) or _short_description(example) or \
        example.name.replace("_", " ").strip().capitalize()
    sc = example.scenario
    dos = (f"DoS: {d['n']} bursts, {format_number(d['jammed_time'])} s of {format_number(rep['choices']['horizon'])} s "
           f"(level {format_number(d['level'])}, {d['jammed_instants']} of {d['steps']} instants jammed)")
    if o.get("identical_states"):
        result = "all agents identical throughout"
    elif o.get("nonfinite_from") is not None:
        result = "consensus fails (state became non-finite)"
    elif o["consensus"]:
        result = f"consensus reached (max|δ| down to {format_number(o['disagreement_ratio'], '.2g')} of its start)"
    elif o["diverged"]:
        result = f"consensus fails (max|δ| grows {format_number(o['disagreement_ratio'], '.3g')}-fold)"
    else:
        result = f"no consensus within the horizon (max|δ| at {format_number(o['disagreement_ratio'], '.2g')} of its start)"
    agents = f"{sc.N} agent{'s' if sc.N != 1 else ''}, {sc.n} state{'s' if sc.n != 1 else ''} each"
    return f"{name}: {agents}; {dos}; {result}"


def dump_json(obj) -> str:
    """Strict JSON (no NaN/Infinity tokens)."""
    return json.dumps(json_value(obj), indent=2, allow_nan=False)
