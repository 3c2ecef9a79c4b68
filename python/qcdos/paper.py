"""Every number the paper's Section IV prints, beside the value qcdos computes.

:func:`compare` returns one row per printed number (or printed claim) of one
of the two examples. The printed values are literals — they are what the
paper says; every computed value comes from the run, its
:func:`qcdos.design.analyze` report or the scenario, never from this file.

Each row is a dict:

``quantity``  what is printed, in words
``symbol``    the paper's symbol or expression (plain text)
``equation``  where the paper defines it (its equation label or section)
``paper``     the printed text, e.g. ``"0.8146"`` or ``"[-5, 5]"``
``computed``  qcdos's value (a number, a list, a bool, or None when undefined)
``shown``     ``computed`` as text, at the paper's precision where it has one
``verdict``   ``"match"``, ``"rounding"``, ``"differs"`` or ``"not computed"``
``reason``    one line: why the row is not a plain match (empty for a match)
``docs``      the docs section with the details (a path with an anchor)

Verdicts compare at the printed precision: a number with d decimals is a
``match`` when the computed value rounds to it at d decimals, ``rounding``
when it is within one unit of the last printed place (the paper rounded from
unrounded inputs), and ``differs`` otherwise. Printed inputs (matrices,
gains, the quantizer range) match when the example uses exactly them.
Printed claims ("consensus is achieved") match when the run shows them.
"""

from __future__ import annotations

import math
from decimal import Decimal

import numpy as np

__all__ = ["VERDICTS", "compare", "level_sweep", "printed_precision", "verdict_at_precision"]

#: The verdicts a row can have.
VERDICTS = ("match", "rounding", "differs", "not computed")

THEORY = "docs/theory.md#section-iv-computed-vs-printed"
REPRODUCE_CHOICES = "docs/reproduce.md#choices-the-paper-leaves-open"
REPRODUCE_OUTCOMES = "docs/reproduce.md#measured-outcomes-seed-0-reportjson"
REPRODUCE_LEVEL = "docs/reproduce.md#raising-the-dos-level-of-the-general-example"

#: The level the paper says makes the general example diverge ("about 0.4"),
#: and the DoS generator's statistics that give it: n and |Xi| scaled together
#: from (15, 1.9 s) over 10 s, as in docs/reproduce.md's sweep.
DIVERGENCE_LEVEL = {"n_intervals": 18, "jammed_time": 2.2, "seeds": range(20)}


def printed_precision(text: str) -> int:
    """Decimals of a printed number (``"0.8146"`` -> 4, ``"301920"`` -> 0)."""
    exponent = Decimal(text).as_tuple().exponent
    return max(0, -int(exponent))


def verdict_at_precision(printed: str, computed) -> str:
    """``match``, ``rounding`` or ``differs`` for a computed number against a printed one.

    Parameters
    ----------
    printed : str
        The number as the paper prints it; its decimals set the precision.
    computed : float or None
        qcdos's value; None or a non-finite value (undefined) ``differs``.

    Returns
    -------
    str
        ``"match"`` when ``computed`` rounds to ``printed``, ``"rounding"``
        when it is within one unit of the last printed place, else ``"differs"``.
    """
    if computed is None or not math.isfinite(float(computed)):
        return "differs"
    d = printed_precision(printed)
    p = float(printed)
    # Decimal rounding (half-up) of the exact binary value, so 0.15000000000000002 -> 0.15.
    rounded = float(Decimal(repr(float(computed))).quantize(Decimal(1).scaleb(-d), rounding="ROUND_HALF_UP"))
    if rounded == p:
        return "match"
    if abs(float(computed) - p) <= 10.0 ** (-d) * (1 + 1e-9):
        return "rounding"
    return "differs"


def _show(value, printed: str | None = None) -> str:
    if value is None:
        return "undefined"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        if printed is not None:
            # one more decimal than printed, so a "rounding" row shows why
            return f"{value:.{printed_precision(printed) + 1}f}"
        return f"{value:.6g}"
    return str(value)


def _compact(arr: np.ndarray) -> str:
    """A matrix as the paper prints it, one row per bracket: ``[[1.1162, 0.1109], [0.2218, 1.1162]]``."""
    if arr.size == 1:
        return f"{float(arr.ravel()[0]):g}"
    if arr.ndim == 1:
        return "[" + ", ".join(f"{v:g}" for v in arr) + "]"
    return "[" + ", ".join(_compact(row) for row in arr) + "]"


def _number_row(quantity, symbol, equation, printed, computed, reason_if_not_match="", docs=THEORY):
    verdict = verdict_at_precision(printed, computed)
    return {"quantity": quantity, "symbol": symbol, "equation": equation, "paper": printed,
            "computed": computed, "shown": _show(computed, printed), "verdict": verdict,
            "reason": "" if verdict == "match" else reason_if_not_match, "docs": "" if verdict == "match" else docs}


def _input_row(quantity, symbol, printed_text, printed_value, used):
    used_arr = np.asarray(used, dtype=float)
    same = used_arr.shape == np.shape(printed_value) and np.array_equal(used_arr, np.asarray(printed_value, float))
    shown = _compact(used_arr)
    return {"quantity": quantity, "symbol": symbol, "equation": "Sec. IV (input)", "paper": printed_text,
            "computed": used_arr.tolist(), "shown": shown, "verdict": "match" if same else "differs",
            "reason": "" if same else "the example does not use the printed value",
            "docs": "" if same else REPRODUCE_CHOICES}


def _claim_row(quantity, symbol, equation, printed, holds, shown, reason_if_not, docs):
    return {"quantity": quantity, "symbol": symbol, "equation": equation, "paper": printed,
            "computed": bool(holds), "shown": shown, "verdict": "match" if holds else "differs",
            "reason": "" if holds else reason_if_not, "docs": "" if holds else docs}


def _not_computed(quantity, symbol, equation, printed, reason):
    return {"quantity": quantity, "symbol": symbol, "equation": equation, "paper": printed,
            "computed": None, "shown": "—", "verdict": "not computed", "reason": reason, "docs": ""}


def _theta_follows_dos(trace) -> tuple[int, int]:
    """Instants where θ moved as the paper says (down when delivered, up when jammed), of all."""
    theta = np.asarray(trace.theta, dtype=float)
    jam = np.asarray(trace.jammed, bool)[1:]
    step = np.diff(theta)
    ok = np.where(jam, step > 0, step < 0)
    return int(ok.sum()), int(ok.size)


def level_sweep(example, n_intervals: int, jammed_time: float, seeds) -> dict:
    """Median final/initial disagreement of ``example`` over random DoS draws of given statistics.

    Parameters
    ----------
    example : Example
        Supplies the scenario, horizon and steps.
    n_intervals, jammed_time : int, float
        Statistics of every draw (:func:`qcdos.dos.random_schedule`, continuous placement).
    seeds : iterable of int
        One draw per seed.

    Returns
    -------
    dict
        ``level`` (Δ/τ_D + 1/T of the draws), ``median_ratio``, ``diverged``
        (draws with ratio > 1), ``draws``.
    """
    from .batch import simulate_many
    from .dos import random_schedule

    dt = example.scenario.delta_t
    draws = [random_schedule(example.horizon, n_intervals, jammed_time, int(s), delta_t=dt) for s in seeds]
    summary = simulate_many(example.scenario, draws, example.steps, threads=1)
    ratio = np.asarray(summary["ratio"], dtype=float)
    level = float(draws[0].statistics(example.horizon, dt).level)
    return {"level": level, "median_ratio": float(np.median(ratio)),
            "diverged": int(np.count_nonzero(ratio > 1.0)), "draws": len(draws)}


def compare(key: str, example, trace, report: dict, sweep: dict | None = None) -> list[dict]:
    """The paper-vs-computed rows of one example.

    Parameters
    ----------
    key : {"general", "scalar"}
        Which of the paper's Section IV examples ``example`` is.
    example : Example
        ``qcdos.examples.paper_general(...)`` or ``paper_scalar(...)``.
    trace : Trace
        Its simulation.
    report : dict
        :func:`qcdos.report.build_report` of that run (with its ``design_full``).
    sweep : dict, optional
        :func:`level_sweep` at the level the paper calls divergent (general
        example only); without it that row is ``not computed``.

    Returns
    -------
    list of dict
        One row per printed number or claim (see the module docstring).
    """
    if key == "general":
        return _general(example, trace, report, sweep)
    if key == "scalar":
        return _scalar(example, trace, report)
    from .errors import ConfigError

    raise ConfigError("key", f"must be 'general' or 'scalar' (the paper's two examples), got {key!r}")


def _design(report):
    des = report.get("design_full")
    if des is None:
        from .errors import DesignError

        raise DesignError("analyze", f"the design calculator failed: {report.get('design', {}).get('error')}")
    return des


def _dos_rows(report, horizon_text, n_text, xi_text):
    dos = report["dos"]
    return [
        _number_row("DoS intervals in the horizon", f"n(0, {horizon_text})", "Sec. IV", n_text, dos["n"],
                    "the generator draws exactly the printed count", REPRODUCE_CHOICES),
        _number_row("DoS time in the horizon [s]", f"|Ξ(0, {horizon_text})|", "Sec. IV", xi_text,
                    dos["jammed_time"], "the generator draws exactly the printed time", REPRODUCE_CHOICES),
    ]


def _general(example, trace, report, sweep):
    sc, des, dos, out = example.scenario, _design(report), report["dos"], report["outcome"]
    # The printed γ0, C_A, C_J put into the printed formula (paper literals only).
    printed_formula = -math.log(0.9583) / math.log(1.0607 * 1.1070)
    rows = [
        _input_row("number of agents", "N", "4", 4, sc.N),
        _input_row("system matrix", "A", "[[1.1162, 0.1109], [0.2218, 1.1162]]",
                   [[1.1162, 0.1109], [0.2218, 1.1162]], sc.A),
        _input_row("input matrix", "B", "[[0.1052, 0.0053], [0, 0.1052]]", [[0.1052, 0.0053], [0.0, 0.1052]], sc.B),
        _input_row("output matrix", "C", "[1, 2]", [[1.0, 2.0]], sc.C),
        _input_row("sampling period [s]", "Δ", "0.1", 0.1, sc.delta_t),
        _input_row("feedback gain", "K", "diag(4.2, 4.2)", [[4.2, 0.0], [0.0, 4.2]], sc.K),
        _input_row("observer gain", "F", "[0.2757, 0.2134]ᵀ", [[0.2757], [0.2134]], sc.F),
        _input_row("zoom-in factor", "γ1", "0.85", 0.85, sc.gamma1),
        _input_row("zoom-out factor", "γ2", "1.4", 1.4, sc.gamma2),
        _input_row("quantization range used", "[−R, R]", "[−5, 5]", 5, sc.R),
        _input_row("simulation horizon [s]", "", "10", 10.0, example.horizon),
        *_dos_rows(report, "10", "15", "1.9"),
        _number_row("average dwell time [s]", "τ_D", "Sec. IV (≈)", "0.6667", dos["tau_D"]),
        _number_row("inverse duration parameter", "1/T", "Sec. IV (≈)", "0.19", 1.0 / dos["T"]),
        _number_row("frequency part of the DoS level", "Δ/τ_D", "Sec. IV (≈)", "0.15", dos["delta_over_tau_D"]),
        _number_row("DoS level", "Δ/τ_D + 1/T", "Sec. IV (≈)", "0.34", dos["level"]),
        _number_row("consensus spectral radius", "ρ(J)", "(J), Lemma 3", "0.8146", des["rho_J"]),
        _number_row("spectral radius of A", "ρ(A)", "Lemma 3", "1.2731", des["rho_A"],
                    "the eigenvalues of the printed A are 1.1162 ± √(0.1109·0.2218); the paper presumably "
                    "used an unrounded A"),
        _number_row("transient constant of J", "C_J", "Lemma 3 (2-norm)", "1.1070", des["C_J"]),
        _number_row("transient constant of A", "C_A", "Lemma 3 (2-norm)", "1.0607", des["C_A"]),
        _number_row("observer spectral radius", "ρ(A − FC)", "(51)", "0.81", des["rho_observer"]),
        _claim_row("observer faster than consensus", "ρ(A − FC) < ρ(J)", "Sec. IV", "yes",
                   des["rho_observer"] < des["rho_J"], _show(des["rho_observer"] < des["rho_J"]),
                   "the example's F does not satisfy it", THEORY),
        _number_row("contraction rate", "γ0", "(47)", "0.9583", des["gamma0"]),
        _number_row("Lemma 3 frequency bound", "−ln γ0 / ln(C_A C_J)", "(bound Lemma 3)", "0.3257",
                    des["lemma3_bound"],
                    f"the printed γ0, C_A, C_J give {printed_formula:.4f} too; 0.3257 is (DoS bound)'s "
                    "−ln γ1/(ln γ2 − ln γ1), printed a paragraph later"),
        _claim_row("(bound Lemma 3) holds", "Δ/τ_D < −ln γ0 / ln(C_A C_J)", "(bound Lemma 3)",
                   "yes (0.15 < 0.3257)",
                   dos["delta_over_tau_D"] < des["lemma3_bound"],
                   f"{_show(dos['delta_over_tau_D'], '0.15')} < {_show(des['lemma3_bound'], '0.3257')}: "
                   f"{_show(dos['delta_over_tau_D'] < des['lemma3_bound'])}",
                   "the generated DoS violates the frequency bound", THEORY),
        _number_row("quantizer range Theorem 1 asks for", "(2R+1)σ ≥", "(Theorem quantizer)", "301920",
                    des["quantizer_rhs"],
                    f"depends on C_x0, θ0, σ, η, which the paper does not print; with the example's "
                    f"C_x0 = {example.C_x0:g}, θ0 = {sc.theta0:g}, σ = {sc.sigma:g}, η = {des['eta']:.4g} it asks "
                    f"for R ≥ {des['R_required']} ({des['bits_required']} bits), against the R = {sc.R} used"),
        _number_row("DoS bound for consensus", "−ln γ1 / (ln γ2 − ln γ1)", "(DoS bound)", "0.3257",
                    des["theorem1_bound"]),
        _claim_row("the DoS level exceeds (DoS bound)", "Δ/τ_D + 1/T > bound", "Sec. IV", "yes (0.34 > 0.3257)",
                   dos["level"] > des["theorem1_bound"],
                   f"{_show(dos['level'], '0.34')} vs {_show(des['theorem1_bound'], '0.3257')}",
                   "the generated DoS level is below the bound", THEORY),
        _claim_row("consensus is still achieved (Fig. 1)", "δ_i(k) → 0", "Fig. 1", "yes", out["consensus"],
                   f"final/initial max|δ| = {out['disagreement_ratio']:.3g}",
                   "the run does not reach consensus", REPRODUCE_OUTCOMES),
        _claim_row("θ(k) decreases without DoS and increases under DoS (Fig. 1)", "θ(k)", "Fig. 1", "yes",
                   *_theta_claim(trace), REPRODUCE_OUTCOMES),
        _claim_row("the quantizer is not overflowed (Fig. 1)", "|z_i(k)| ≤ R", "Fig. 1", "yes",
                   out["overflow_count"] == 0 and out["max_abs_index"] <= sc.R,
                   f"largest |index| {out['max_abs_index']} of R = {sc.R}, {out['overflow_count']} overflow(s)",
                   "the run overflows the quantizer", REPRODUCE_CHOICES),
    ]
    if sweep is None:
        rows.append(_not_computed("δ diverges when the DoS level is raised", "Δ/τ_D + 1/T ≈ 0.4", "Sec. IV",
                                  "about 0.4", "the level sweep was not run"))
    else:
        diverges = sweep["median_ratio"] > 1.0
        rows.append(_claim_row(
            "δ diverges when the DoS level is raised", "Δ/τ_D + 1/T ≈ 0.4", "Sec. IV", "about 0.4", diverges,
            f"level {sweep['level']:.2f}: median final/initial max|δ| {sweep['median_ratio']:.2g} over "
            f"{sweep['draws']} draws, {sweep['diverged']} diverged",
            "at this level qcdos measures slower convergence, not divergence; the docs' sweep over levels "
            "shows where the median run starts to grow", REPRODUCE_LEVEL))
    return rows


def _theta_claim(trace):
    followed, total = _theta_follows_dos(trace)
    return followed == total, f"{followed} of {total} instants", "θ moved against the DoS at some instants"


def _scalar(example, trace, report):
    sc, des, dos, out, unq = (example.scenario, _design(report), report["dos"], report["outcome"],
                              report["unquantized"])
    a = float(np.asarray(sc.A).ravel()[0])
    rows = [
        _input_row("number of agents", "N", "4", 4, sc.N),
        _input_row("system matrix", "A", "1.1", [[1.1]], sc.A),
        _input_row("input matrix", "B", "1", [[1.0]], sc.B),
        _input_row("feedback gain", "K", "0.44", [[0.44]], sc.K),
        _input_row("sampling period [s]", "Δ", "0.1", 0.1, sc.delta_t),
        _input_row("zoom-in factor", "γ1", "0.67", 0.67, sc.gamma1),
        _input_row("quantization range used", "[−R, R]", "[−19, 19]", 19, sc.R),
        _input_row("simulation horizon [s]", "", "25", 25.0, example.horizon),
        _number_row("consensus spectral radius", "ρ(J)", "(J)", "0.66", des["rho_J"]),
        _number_row("zoom-out factor of Prop. 2", "γ2 = exp(ln γ1 ln A / ln ρ(J))", "(gamma 2 DoS)", "1.0962",
                    des["gamma2_scalar"]),
        _claim_row("the zoom-out factor is below A", "γ2 < A", "Sec. IV", "yes (1.0962 < A)",
                   des["gamma2_scalar"] < a, _show(des["gamma2_scalar"] < a),
                   "γ2 of (gamma 2 DoS) is not below A", THEORY),
        _number_row("quantizer range Prop. 2 asks for", "(2R+1)σ ≥", "Prop. 2", "183890", des["quantizer_rhs"],
                    f"undefined for this DoS: γ4 = {_show(des['gamma4'])} ≥ 1, so C_7 is not finite; the printed "
                    "value also rests on unprinted C_x0, θ0, σ, η"),
        _number_row("DoS bound for consensus", "−ln ρ(J) / (ln A − ln ρ(J))", "(72)", "0.8134",
                    des["scalar_dos_bound"]),
        _number_row("DoS bound for consensus, from the printed γ2", "−ln γ1 / (ln γ2 − ln γ1)", "(72), (67)",
                    "0.8134", des["scalar_consensus_bound"],
                    f"(72)'s first and last expressions agree only for the exact γ2 "
                    f"({_show(des['gamma2_scalar'])}); the printed, rounded γ2 = {sc.gamma2:g} gives the value "
                    "shown"),
        *_dos_rows(report, "25", "28", "20.5"),
        _number_row("average dwell time [s]", "τ_D", "Sec. IV (≈)", "0.8929", dos["tau_D"]),
        _number_row("duration parameter", "T", "Sec. IV (≈)", "1.2195", dos["T"]),
        _number_row("DoS level", "Δ/τ_D + 1/T", "Sec. IV (≈)", "0.9320", dos["level"]),
        _claim_row("the DoS level exceeds (72)", "Δ/τ_D + 1/T > 0.8134", "Sec. IV", "yes (0.9320 > 0.8134)",
                   dos["level"] > des["scalar_dos_bound"],
                   f"{_show(dos['level'], '0.9320')} vs {_show(des['scalar_dos_bound'], '0.8134')}",
                   "the generated DoS level is below the bound", THEORY),
        _claim_row("|δ_i(k)| → 0: consensus (Fig. 2)", "|δ_i(k)| → 0", "Fig. 2", "yes", out["consensus"],
                   f"final/initial max|δ| = {out['disagreement_ratio']:.3g}",
                   f"{unq['jammed']} of {unq['jammed'] + unq['successful']} instants are jammed "
                   f"({unq['jammed_fraction']:.3f}), above the {unq['critical_fraction']:.4f} that even "
                   f"unquantized consensus tolerates (predicted factor {unq['predicted_factor']:.3g})",
                   REPRODUCE_OUTCOMES),
        _claim_row("θ(k) increases under DoS and decreases without (Fig. 2)", "θ(k)", "Fig. 2", "yes",
                   *_theta_claim(trace), REPRODUCE_OUTCOMES),
        _claim_row("Q̂_i(k) does not diverge under DoS; range [−19, 19] suffices (Fig. 2)", "|z_i(k)| ≤ R",
                   "Fig. 2", "yes", out["overflow_count"] == 0 and out["max_abs_index"] <= sc.R,
                   f"largest |index| {out['max_abs_index']} of R = {sc.R}, {out['overflow_count']} overflow(s)",
                   "the run overflows the quantizer", REPRODUCE_CHOICES),
        _not_computed("zoom-out factor of the earlier IFAC paper", "γ2", "Sec. IV (cited)", "4.0333",
                      "a result of the cited earlier paper, whose design qcdos does not implement"),
        _not_computed("DoS bound of the earlier IFAC paper", "", "Sec. IV (cited)", "0.2037",
                      "a result of the cited earlier paper, whose design qcdos does not implement"),
    ]
    return rows
