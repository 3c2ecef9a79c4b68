"""The bracket's dict (:func:`qcdos.adversary.bracket.run_bracket`) as a page and a figure.

:func:`to_markdown` writes ``bracket.md`` (the table of certified vs measured
numbers, then the adversary against random DoS for every objective);
:func:`bracket_figure` draws its three panels (tolerable jammed fraction, bits
per component, gamma2) with matplotlib. Both read the dict only; import them
from :mod:`qcdos.adversary.bracket`, which re-exports them.
"""

from __future__ import annotations

import math

__all__ = ["to_markdown", "bracket_figure"]


def _f(v, digits=4):
    if v is None:
        return "—"
    if isinstance(v, float):
        if math.isinf(v):
            return "∞"
        return f"{v:.{digits}g}"
    return str(v)


def _rand_ci(e):
    if not e:
        return ""
    return f"P = {e['p']:.2f} [{e['ci'][0]:.2f}, {e['ci'][1]:.2f}] at J = {e['J']}"


def _sat_random(sat: dict) -> str:
    r = sat.get("random_at_that_budget")
    if not r:
        return "—"
    w = sat["without_dos"]
    return (f"at {r['J']} jammed: {r['successes']} of {r['runs']} draws saturate "
            f"(P = {r['p']:.2f} [{r['ci'][0]:.2f}, {r['ci'][1]:.2f}]); without DoS: "
            f"{'saturates' if w['successes'] else 'no saturation'}")


def to_markdown(data: dict, figure: str | None = None) -> str:
    """The bracket's report (markdown)."""
    r = data["rows"]
    fr, bi, g2 = r["jammed_fraction"], r["bits"], r["gamma2"]
    steps = data["steps"]
    conf = int(round(100 * data["confidence"]))

    def rnd(x):
        at, be = x["at"], x["beyond"]
        # No failing neighbour: the largest value searched still passes, the threshold is at or above it.
        s = f"**{'≥ ' if be is None and x['value'] is not None else ''}{_f(x['value'])}**"
        if at and "p" in at:
            s += f" ({_rand_ci(at)}"
            s += f"; next: {_rand_ci(be)})" if be else ")"
        return s

    def adv(x, field_="worst_ratio"):
        at, be = x["at"], x["beyond"]
        s = f"**{'≥ ' if be is None and x['value'] is not None else ''}{_f(x['value'])}**"
        if at:
            s += f" (worst found: {field_.split('_')[1]} {_f(at.get(field_))}"
            s += f"; at the next value the attacker found {_f(be.get(field_))})" if be else ")"
        return s

    lines = [f"# The bracket: certified vs measured, {data['example']}", "",
             f"{steps} instants, R = {data['R']}, random DoS in bursts of mean length {data['burst']:.4g}; "
             f"random thresholds for P(consensus) >= {data['target']:g} over {data['effort']['seeds']} draws "
             f"({conf} % Clopper-Pearson intervals); adversarial values from the search "
             f"(threshold attacks: {data['effort']['threshold_attack']}). "
             f"{data['attacks']} attacks, {data['simulations']} simulations, {data['seconds']:.0f} s.", "",
             "| quantity | certified (Lemma 3 / Theorem 1) | random DoS | adversary (search) | unquantized, random | unquantized, adversary |",
             "|---|---|---|---|---|---|",
             f"| tolerable jammed fraction J/{steps} | {_f(fr['certified_any_placement'])} any placement, "
             f"{_f(fr['certified_random_bursts'])} random bursts (and R ≥ R_required) | {rnd(fr['random'])} | "
             f"{adv(fr['adversarial'])} | {rnd(fr['unquantized_random'])} | {adv(fr['unquantized_adversarial'])} |",
             f"| smallest budget forcing saturation (R = {data['R']}) | — | "
             f"{_sat_random(fr['forced_saturation'])} | **{_f(fr['forced_saturation']['adversary_jammed'])}** jammed "
             f"instants (peak {_f((fr['forced_saturation']['at'] or {}).get('worst_peak'))}) | — | — |",
             f"| minimal R (bits/component), {bi['budget_jammed']} jammed | R ≥ {_f(bi['theorem1_R_required'])} "
             f"({_f(bi['theorem1_bits'])} bits); data-rate floor {bi['data_rate_floor_bits_per_sample']:.3f} bits/sample | "
             f"R = {_f(bi['random']['R'])} ({_f(bi['random']['bits'])} bits; {_rand_ci(bi['random']['at'])}) | "
             f"R = {_f(bi['adversarial']['R'])} ({_f(bi['adversarial']['bits'])} bits) | — | — |",
             f"| minimal R without any saturation | — | R = {_f(bi['random_no_saturation']['R'])} "
             f"({_f(bi['random_no_saturation']['bits'])} bits; {_rand_ci(bi['random_no_saturation']['at'])}) | "
             f"R = {_f(bi['adversarial_no_saturation']['R'])} ({_f(bi['adversarial_no_saturation']['bits'])} bits) | — | — |",
             f"| smallest γ2, {g2['budget_jammed']} jammed | {g2['paper_condition']}; Lemma 3 + Theorem 1: "
             f"{'(' + _f(g2['certified_interval'][0]) + ', ' + _f(g2['certified_interval'][1]) + ')' if g2['certified_interval'] else 'empty'}"
             f" (level {_f(g2['certified_for_level'])}) | {_f(g2['random']['value'])} "
             f"({_rand_ci(g2['random']['at'])}) | {_f(g2['adversarial']['value'])} | — | — |", "",
             f"## Adversary vs random DoS at equal budget ({bi['budget_jammed']} of {steps} instants jammed)", "",
             "| objective | no DoS | adversary | random: mean [95 % CI] | random: max | random reaching the adversary | margin over the best random | verdict |",
             "|---|---|---|---|---|---|---|---|"]
    for obj, o in data["objectives"].items():
        rr = o["random"]
        verdict = ("beats every random draw" if o["beats_random"] else
                   "beats the random mean, not the best draw" if o["beats_random_mean"] else "does not beat random DoS")
        lines.append(f"| {obj} ({o['label']}) | {_f(o.get('no_dos'))} | {_f(o['adversary'])} | {_f(rr['mean'])} [{_f(rr['mean_ci'][0])}, "
                     f"{_f(rr['mean_ci'][1])}] | {_f(rr['max'])} | {rr['reached']}/{rr['seeds']} "
                     f"[{rr['reached_ci'][0]:.3f}, {rr['reached_ci'][1]:.3f}] | {_f(rr['margin_over_max'])} | {verdict} |")
    saved = [f"`{o['saved']}` ({'replays bit for bit' if o.get('replay_identical') else 'NOT identical'})"
             for o in data["objectives"].values() if "saved" in o]
    if saved:
        lines += ["", "Worst schedules, saved and replayed with qcdos.simulate: " + ", ".join(saved) + "."]
    lines += ["", "Disagreement scores are log10 of the ratio D(k*)/D(0); saturation scores the peak "
              "|χ|/((2R+1)σ) (above 1: an encoder saturated); time is in instants (steps + 1: never within the horizon).",
              "", "Adversarial numbers come from a search, not a proof: a schedule the search did not find may do "
              "worse, so the adversary's tolerable fraction is an upper estimate and its minimal R and γ2 lower "
              "estimates of the true worst case; the effort behind each is in bracket.json. Random thresholds assume "
              "monotonicity in the parameter (every evaluation is listed in bracket.json).", ""]
    if figure:
        lines += [f"![The bracket]({figure})", ""]
    return "\n".join(lines)


def bracket_figure(data: dict):
    """Three panels: tolerable jammed fraction, bits per component, gamma2 (matplotlib)."""
    from ..plot import figure_class

    fig = figure_class()(figsize=(11, 3.8))
    r = data["rows"]
    fr, bi, g2 = r["jammed_fraction"], r["bits"], r["gamma2"]
    colors = {"certified": "C3", "random": "C0", "adversary": "C1", "unquantized": "C2", "floor": "0.4"}

    def panel(ax, items, title, xlabel, log=False):
        for y, (label, value, kind) in enumerate(items):
            if value is None:
                ax.text(0.02, y, "not found in range", va="center", fontsize=7, transform=ax.get_yaxis_transform())
                continue
            ax.plot([value], [y], "o", color=colors[kind], ms=7)
            ax.annotate(f"{value:.4g}", (value, y), textcoords="offset points", xytext=(6, 4), fontsize=7)
        ax.set_yticks(range(len(items)), [it[0] for it in items], fontsize=7)
        ax.set_ylim(-0.7, len(items) - 0.3)
        ax.invert_yaxis()
        if log:
            ax.set_xscale("log")
        ax.set_xlabel(xlabel, fontsize=8)
        ax.set_title(title, fontsize=9)
        ax.grid(axis="x", alpha=0.3)

    ax = fig.add_subplot(1, 3, 1)
    panel(ax, [("certified, any placement", fr["certified_any_placement"], "certified"),
               ("certified, random bursts", fr["certified_random_bursts"], "certified"),
               ("adversary (search)", fr["adversarial"]["value"], "adversary"),
               ("random DoS", fr["random"]["value"], "random"),
               ("unquantized, adversary", fr["unquantized_adversarial"]["value"], "unquantized"),
               ("unquantized, random", fr["unquantized_random"]["value"], "unquantized")],
          f"tolerable jammed fraction (R = {data['R']})", "J / steps")
    ax = fig.add_subplot(1, 3, 2)
    panel(ax, [("Theorem 1", bi["theorem1_bits"], "certified"),
               ("adversary, no saturation", bi["adversarial_no_saturation"]["bits"], "adversary"),
               ("random, no saturation", bi["random_no_saturation"]["bits"], "random"),
               ("adversary, consensus", bi["adversarial"]["bits"], "adversary"),
               ("random, consensus", bi["random"]["bits"], "random"),
               ("data-rate floor (bits/sample)", bi["data_rate_floor_bits_per_sample"], "floor")],
          f"bits per component ({bi['budget_jammed']} jammed)", "bits", log=True)
    ax = fig.add_subplot(1, 3, 3)
    ci = g2["certified_interval"]
    items = [("ρ(A): paper's γ2 > ρ(A)", g2["rho_A"], "certified"),
             ("Lemma 3 + Thm 1: lower end", ci[0] if ci else None, "certified"),
             ("Lemma 3 + Thm 1: upper end", ci[1] if ci else None, "certified"),
             ("adversary (search)", g2["adversarial"]["value"], "adversary"),
             ("random DoS", g2["random"]["value"], "random")]
    panel(ax, items, f"smallest γ2 that works ({g2['budget_jammed']} jammed)", "γ2")
    fig.suptitle(f"{data['example']}: certified bounds vs measured (search effort in bracket.json)", fontsize=10)
    fig.tight_layout()
    return fig
