"""Run an :class:`~qcdos.examples.Example` and report what it shows, beside the theory.

:func:`run_example` simulates (through :func:`_run`) and returns
``(trace, report_dict)``; :func:`to_markdown` turns the dict into the
``report.md`` the CLI writes. The dict is JSON-ready (``inf`` as ``"inf"``).

Sections of the dict
--------------------
* ``choices``: the values the paper leaves open (θ0, σ, R, x0, C_x0, graph, DoS seed/placement).
* ``dos``: statistics of the DoS actually generated (n, |Ξ|, τ_D, T, level, jammed instants).
* ``design``: headline numbers of :func:`qcdos.design.analyze` (full table in ``design_full``).
* ``outcome``: what the simulation shows (disagreement ratio, indices used, overflows, bits).
* ``unquantized``: the instant-count criterion. The disagreement along the slowest mode of
  unquantized consensus evolves as ρ(J)^S ρ(A)^U (S successful, U jammed instants), so
  consensus needs U/(S+U) < -ln ρ(J) / (ln ρ(A) - ln ρ(J)), and the predicted factor
  final/initial is ρ(J)^S ρ(A)^U (exact per mode for scalar agents, a spectral-radius
  estimate otherwise).
* ``explanation``: why the run ends as it does, in plain words (the instant count against
  the measured outcome).
* ``paper_comparison`` (``qcdos reproduce`` only): the rows of :func:`qcdos.paper.compare`,
  every number Section IV prints beside the computed one, with a verdict.
* ``verdict``: plain sentences.

:func:`to_markdown` and :func:`to_html` render the same dicts; :func:`figure_title`
gives the figures' human titles; :func:`dump_json` writes them as strict JSON.
Those four live in :mod:`qcdos.report_render` and are re-exported here.
"""

from __future__ import annotations

import math

import numpy as np

from ._util import format_number, json_value
from .report_render import dump_json, figure_title, to_html, to_markdown
from .trace import Trace

__all__ = ["CONSENSUS_RATIO", "run_example", "build_report", "to_markdown", "to_html", "dump_json",
           "figure_title", "critical_fraction"]

#: Consensus is "reached" when max_i ||δ_i||_inf at the end is below this fraction of its
#: initial value (and no float resolution was lost); it "fails" when it ends above 1.
CONSENSUS_RATIO = 1e-2


def _run(scenario, dos, steps) -> Trace:
    """Simulate with the compiled simulator (faithful mode: real firmware agents)."""
    from .simulate import simulate

    return simulate(scenario, dos, steps, backend="cpp")


# JSON-safe conversion shared with the design report (non-finite floats as strings).
_j = json_value


def _design(example):
    from .design import analyze

    try:
        return analyze(example.scenario, example.dos, C_x0=example.C_x0, horizon=example.horizon), None
    except Exception as exc:  # noqa: BLE001 - the report says what failed instead of dying
        return None, f"{type(exc).__name__}: {exc}"


_DESIGN_KEYS = ("route", "rho_A", "rho_J", "rho_observer", "C_A", "C_J", "gamma1", "gamma2", "gamma0",
                "lemma3_bound", "theorem1_bound", "scalar_dos_bound", "scalar_consensus_bound",
                "eta", "kappa", "tau_D", "T", "dos_level", "M_bound", "M_observed", "quantizer_rhs",
                "R_required", "bits_required")


def build_report(example, trace: Trace, design=None, design_error=None) -> dict:
    """The report dict of one run (see the module docstring)."""
    sc = example.scenario
    dt = sc.delta_t
    st = example.dos.statistics(example.horizon, dt)
    steps = trace.steps
    jam = np.asarray(trace.jammed, bool)
    U = int(jam[1:].sum())
    S = steps - U

    # Raw values (masked=False): the ratio must stay a number; where the float type
    # no longer resolves delta the report says so explicitly (final_resolution_lost,
    # last_resolved_*) instead of passing NaN or noise along silently.
    d = trace.disagreement(masked=False)
    lost_at = np.asarray(trace.resolution_lost, bool)
    d0 = float(d[0])
    dT = float(d[-1])
    ratio = dT / d0 if d0 > 0 else float("nan")
    lost = bool(lost_at.any())
    final_lost = bool(lost_at[-1])
    lost_idx = np.flatnonzero(lost_at)
    resolved_idx = np.flatnonzero(~lost_at)
    last_resolved = int(resolved_idx[-1]) if resolved_idx.size else None
    last_resolved_ratio = (float(d[last_resolved]) / d0 if last_resolved is not None and d0 > 0
                           else float("nan"))
    finite_at = np.isfinite(trace.x).all(axis=(1, 2))
    finite = bool(finite_at.all())
    nonfinite_from = None if finite else int(np.flatnonzero(~finite_at)[0])
    # Every agent holds bitwise the same state at every instant (the network
    # starts at consensus and the identical updates keep it there): delta is
    # exactly 0, the ratio 0/0 is undefined, and the resolution flags (which
    # compare a 0 spread with the rounding of the mean) say nothing.
    bits = trace.x.view(f"u{trace.x.dtype.itemsize}")  # bitwise: -0 and +0 differ
    identical = bool(finite and np.array_equal(bits, np.broadcast_to(bits[:, :1, :], bits.shape)))
    trace.require("z")
    zmax = int(np.abs(trace.z).max())
    ovf = np.asarray(trace.overflow, bool)
    ovf_instants = np.flatnonzero(ovf.any(axis=1))
    bits = int(math.ceil(math.log2(2 * sc.R + 1)))
    consensus = bool(identical or (finite and not lost and ratio <= CONSENSUS_RATIO))
    # A final ratio made of rounding noise is no evidence of divergence either.
    diverged = bool((not finite) or (not identical and not final_lost and ratio > 1.0))

    rho_A = float(np.max(np.abs(np.linalg.eigvals(sc.A))))
    lam = np.linalg.eigvalsh(sc.laplacian.toarray() if hasattr(sc.laplacian, "toarray") else sc.laplacian)
    BK = sc.B @ sc.K
    rho_J = max(float(np.max(np.abs(np.linalg.eigvals(sc.A - li * BK)))) for li in lam[1:])
    crit, crit_reason, permits_always = critical_fraction(rho_J, rho_A)
    frac = U / steps if steps else 0.0
    log_pred = S * math.log(rho_J) + U * math.log(rho_A) if rho_J > 0 else float("-inf")
    predicted = math.exp(log_pred) if log_pred < 700 else float("inf")
    permits = bool(frac < crit) if not math.isnan(crit) else permits_always
    exact = sc.n == 1

    rep = {
        "name": example.name,
        "description": example.description,
        "backend": trace.backend, "mode": trace.mode,
        "choices": {
            "theta0": sc.theta0, "sigma": sc.sigma, "R": sc.R, "C_x0": example.C_x0,
            "x0": sc.x0.tolist(), "gamma1": sc.gamma1, "gamma2": sc.gamma2, "delta_t": dt,
            "N": sc.N, "laplacian_spectrum": [round(float(x), 10) for x in lam],
            "horizon": example.horizon, "steps": steps, "dos_spec": dict(example.dos_spec),
        },
        "dos": {
            "n": int(st.n), "jammed_time": float(st.jammed_time), "tau_D": float(st.tau_D),
            "T": float(st.T), "delta_over_tau_D": dt / float(st.tau_D), "level": float(st.level),
            "steps": int(st.steps), "jammed_instants": int(st.jammed_instants),
            "jammed_fraction": float(st.jammed_fraction),
            "max_consecutive_jammed": int(st.max_consecutive_jammed),
            "intervals": example.dos.to_dict()["intervals"],
        },
        "outcome": {
            "initial_disagreement": d0, "final_disagreement": dT, "disagreement_ratio": ratio,
            "consensus": consensus, "diverged": diverged, "identical_states": identical,
            "nonfinite_from": nonfinite_from, "resolution_lost": lost,
            "final_resolution_lost": final_lost,
            "resolution_lost_instants": int(lost_idx.size),
            "resolution_lost_from": int(lost_idx[0]) if lost_idx.size else None,
            "last_resolved_instant": last_resolved, "last_resolved_ratio": last_resolved_ratio,
            "max_abs_index": zmax, "R": sc.R, "index_fraction_of_R": zmax / sc.R,
            "overflow_count": int(ovf.sum()), "overflow_instants": ovf_instants.tolist(),
            "bits_per_component": bits, "bits_per_transmission": bits * sc.n,
            "successful_instants": S, "jammed_instants": U,
            "consensus_threshold": CONSENSUS_RATIO,
        },
        "unquantized": {
            "rho_J": rho_J, "rho_A": rho_A, "successful": S, "jammed": U, "jammed_fraction": frac,
            "critical_fraction": crit, "critical_fraction_reason": crit_reason,
            "permits_consensus": permits, "predicted_factor": predicted,
            "predicted_log10_factor": log_pred / math.log(10) if math.isfinite(log_pred) else log_pred,
            "exact_per_mode": exact,
        },
    }
    if design is not None:
        dd = design.to_dict()
        rep["design"] = {k: dd.get(k) for k in _DESIGN_KEYS if k in dd}
        rep["design"]["conditions"] = dd.get("conditions", {})
        rep["design"]["violations"] = dd.get("violations", [])
        rep["design"]["unmet_prerequisites"] = dd.get("unmet_prerequisites", {})
        rep["design_full"] = dd
        rr = dd.get("R_required")
        if isinstance(rr, (int, float)) and rr:
            rep["design"]["R_below_theorem1_factor"] = float(rr) / sc.R
    else:
        rep["design"] = {"error": design_error}
    rep["verdict"] = _verdict(rep)
    rep["explanation"] = _explanation(rep)
    return _j(rep)


def critical_fraction(rho_J: float, rho_A: float) -> tuple[float, str, bool | None]:
    """The largest jammed fraction U/(S+U) at which rho(J)^S rho(A)^U < 1 still holds.

    ``S ln rho(J) + U ln rho(A) < 0`` is ``U/(S+U) < -ln rho(J) / (ln rho(A) - ln rho(J))``
    when rho(A) > 1 > rho(J) > 0. At the edges the formula is read as follows
    (docs/theory.md):

    * rho(A) = 1: jammed instants leave the slowest mode unchanged, so every
      fraction below 1 permits consensus; the formula gives exactly 1.
    * rho(J) = 0 (< 1 < rho(A)): one successful instant ends the disagreement;
      the formula's limit as rho(J) -> 0 is 1.
    * rho(A) < 1: jammed instants contract too, every fraction (even 1)
      permits; there is no critical fraction (NaN, ``permits_always`` True).
    * rho(J) >= 1: successful instants do not contract; NaN and no verdict.

    Returns
    -------
    (fraction, reason, permits_always)
        ``reason`` is "" where the formula applies as it stands;
        ``permits_always`` is the verdict where ``fraction`` is NaN (else None).
    """
    if not rho_J < 1:
        return (float("nan"), f"rho(J) = {rho_J:.6g} >= 1: successful instants do not contract the "
                "disagreement, so the instant count gives no criterion", None)
    if abs(rho_A - 1.0) <= 1e-12:
        # rho(A) = 1 up to the rounding of the eigenvalue solver (the formula is continuous there).
        return (1.0, "rho(A) = 1: jammed instants leave the slowest mode unchanged and every successful one "
                "contracts it, so every jammed fraction below 1 permits unquantized consensus; "
                "-ln rho(J)/(ln rho(A) - ln rho(J)) is exactly 1 here", None)
    if rho_A < 1:
        return (float("nan"), f"rho(A) = {rho_A:.6g} < 1: jammed instants contract the disagreement too, so "
                "every jammed fraction (even 1) permits unquantized consensus; there is no critical fraction", True)
    if rho_J == 0:
        return (1.0, "rho(J) = 0: one successful instant ends the disagreement, so every jammed fraction "
                "below 1 permits unquantized consensus; 1 is the limit of -ln rho(J)/(ln rho(A) - ln rho(J)) as rho(J) -> 0", None)
    return -math.log(rho_J) / (math.log(rho_A) - math.log(rho_J)), "", None


def _verdict(rep) -> list[str]:
    o, u, dos, des = rep["outcome"], rep["unquantized"], rep["dos"], rep.get("design", {})
    out = []
    final_lost = o.get("final_resolution_lost", False)
    if o.get("identical_states"):
        out.append("Consensus holds throughout: every agent has bitwise the same state at every instant "
                   "(max|delta| = 0; the final/initial ratio 0/0 is undefined).")
    elif o.get("nonfinite_from") is not None:
        out.append(f"Consensus FAILED: the state became non-finite (inf or NaN) at instant k = "
                   f"{o['nonfinite_from']}.")
    elif o["consensus"]:
        out.append(f"Consensus reached: max|delta| fell to {o['disagreement_ratio']:.3g} of its initial value "
                   f"(threshold {CONSENSUS_RATIO:g}).")
    elif final_lost and not o["diverged"]:
        lr = o["last_resolved_instant"]
        last = ("no instant is resolved" if lr is None else
                f"the last resolved instant, k = {lr}, shows {_g3(o['last_resolved_ratio'])} of the initial value")
        out.append("Consensus cannot be judged at the horizon: float resolution of delta = x - mean(x) is lost "
                   f"at the final instant, so the final/initial ratio {o['disagreement_ratio']:.3g} is rounding "
                   f"noise, not a measurement; {last}.")
    elif o["diverged"]:
        out.append(f"Consensus FAILED: max|delta| grew to {o['disagreement_ratio']:.3g} times its initial value.")
    else:
        out.append(f"Consensus not reached within the horizon: max|delta| is {o['disagreement_ratio']:.3g} "
                   f"of its initial value (threshold {CONSENSUS_RATIO:g}).")
    if o["resolution_lost"] and not final_lost and not o.get("identical_states"):
        out.append(f"Float resolution of delta = x - mean(x) was lost at {o.get('resolution_lost_instants', '?')} "
                   f"instant(s) (first k = {o.get('resolution_lost_from')}); disagreement values there are "
                   "rounding noise (the final instant is resolved).")
    out.append(f"DoS generated: n = {dos['n']}, |Xi| = {dos['jammed_time']:.4g} s, level Delta/tau_D + 1/T = "
               f"{dos['level']:.4g}; {dos['jammed_instants']} of {dos['steps']} instants jammed "
               f"({dos['jammed_fraction']:.3f}).")
    cf = u["critical_fraction"]
    reason = u.get("critical_fraction_reason", "")
    if u["permits_consensus"] is not None:
        word = "permits" if u["permits_consensus"] else "does NOT permit"
        versus = (f"critical fraction {cf:.4f}" + (f" [{reason}]" if reason else
                                                   " = -ln rho(J)/(ln rho(A) - ln rho(J))")
                  if isinstance(cf, float) else f"no critical fraction [{reason}]")
        out.append(f"Instant count {word} unquantized consensus: jammed fraction {u['jammed_fraction']:.3f} vs "
                   f"{versus}; predicted factor rho(J)^S rho(A)^U = "
                   f"{u['rho_J']:.4g}^{u['successful']} * {u['rho_A']:.4g}^{u['jammed']} = "
                   f"{u['predicted_factor']:.3g}" + ("" if u["exact_per_mode"] else " (spectral-radius estimate)")
                   + _measured(o))
    elif reason:
        out.append(f"Instant count gives no verdict on unquantized consensus: {reason}.")
    out.append(f"Quantizer: largest |index| {o['max_abs_index']} of R = {o['R']}, {o['overflow_count']} "
               f"overflow(s), {o['bits_per_transmission']} bits per transmission.")
    scalar = des.get("route") == "proposition2"
    result = "Proposition 2" if scalar else "Theorem 1"
    unmet = des.get("unmet_prerequisites", {})
    if "R_below_theorem1_factor" in des:
        out.append(f"Theorem 1 asks for R >= {des['R_required']}; the R = {o['R']} used is "
                   f"{des['R_below_theorem1_factor']:.4g} times smaller"
                   + (f" (but Theorem 1 does not apply here: {'; '.join(unmet['quantizer range R sufficient'])})."
                      if unmet.get("quantizer range R sufficient") else "."))
    bound = des.get("scalar_consensus_bound") if scalar else des.get("theorem1_bound")
    where = "((67), Prop. 2)" if scalar else "((DoS bound), Thm 1)"
    if isinstance(bound, float) and unmet.get("DoS consensus bound"):
        # The inequality holds, but a condition the bound rests on fails: no level is certified.
        formula = "the bound (67)" if scalar else "-ln gamma1/(ln gamma2 - ln gamma1) of (DoS bound)"
        out.append(f"No sufficient DoS bound is established: {result} does not apply here, because "
                   f"{'; '.join(unmet['DoS consensus bound'])}. ({formula} evaluates to {bound:.4g}; "
                   f"the DoS level is {dos['level']:.4g}.)")
    elif isinstance(bound, float):
        rel = "below" if dos["level"] < bound else "above"
        out.append(f"DoS level {dos['level']:.4g} is {rel} the theoretical sufficient bound {bound:.4g} {where}.")
    return out


def _measured(o) -> str:
    """The measured final/initial ratio, for the instant-count sentence of the verdict."""
    if o.get("identical_states"):
        return "; measured: no disagreement at all (identical states)."
    if o.get("nonfinite_from") is not None:
        return "; measured: none (the state became non-finite)."
    note = " (rounding noise: final instant not resolved)." if o.get("final_resolution_lost") else "."
    return f"; measured {o['disagreement_ratio']:.3g}" + note


# A report number with a format spec; the JSON strings "nan"/"inf" pass through (shared with the CLI via _util).
_g3 = format_number


def _explanation(rep) -> str:
    """Why the run ends as it does: the instant count of unquantized consensus against the measurement."""
    o, u, dos, des = rep["outcome"], rep["unquantized"], rep["dos"], rep.get("design", {})
    cf = u["critical_fraction"]
    if o.get("identical_states"):
        return "Every agent starts at the same state and stays there, so there is no disagreement to remove."
    if not (isinstance(cf, float) and math.isfinite(cf)) or not isinstance(u["predicted_factor"], float):
        reason = u.get("critical_fraction_reason") or "the instant count has no finite threshold for this scenario"
        return f"{reason[0].upper()}{reason[1:]}; only the measured outcome above tells what happened."
    total = u["successful"] + u["jammed"]
    mode = ("exactly, mode by mode, for scalar agents" if u["exact_per_mode"]
            else "as a spectral-radius estimate for vector agents")
    count = (f"The DoS jammed {u['jammed']} of {total} instants (fraction {u['jammed_fraction']:.3f}). "
             f"Even with exact, unquantized exchange, the disagreement shrinks by rho(J) = {u['rho_J']:.4g} at a "
             f"delivered instant and grows by rho(A) = {u['rho_A']:.4g} at a jammed one ({mode}), so it can "
             f"shrink overall only while the jammed fraction stays below -ln rho(J)/(ln rho(A) - ln rho(J)) = "
             f"{cf:.4f}; the predicted factor is rho(J)^S rho(A)^U = {u['predicted_factor']:.3g}.")
    measured = _measured(o).lstrip("; ").rstrip(".")
    if u["permits_consensus"] and o["consensus"]:
        tail = f" The count permits consensus and the quantized run follows it ({measured})"
    elif not u["permits_consensus"] and not o["consensus"]:
        tail = (f" The jammed fraction is above that threshold, so no quantizer could give consensus under this "
                f"DoS: the failure is the attacker's, not the quantization's ({measured})")
    elif u["permits_consensus"]:
        ovf = o["overflow_count"]
        tail = (f" The count permits consensus, yet the quantized run does not reach it ({measured}): the loss is "
                f"the quantized scheme's (the zoom scale grows by gamma2 = {rep['choices']['gamma2']:g} per jammed "
                f"instant; {ovf} quantizer overflow(s))" + ("" if ovf == 0 else ", which corrupt the exchanged states"))
    else:
        tail = (f" The count forbids consensus, yet the run ends below the threshold ({measured}); the count is "
                "a spectral-radius estimate, not exact, for vector agents")
    bound = des.get("scalar_consensus_bound") if des.get("route") == "proposition2" else des.get("theorem1_bound")
    level = ""
    unmet = (des.get("unmet_prerequisites") or {}).get("DoS consensus bound")
    if isinstance(bound, float) and unmet:
        level = (f" The paper's sufficient DoS bound ({bound:.4g}) is not established for this scenario "
                 f"({'; '.join(unmet)}), so the paper's guarantee does not apply at any DoS level.")
    elif isinstance(bound, float):
        level = (f" The paper's sufficient condition is a bound on the DoS level: {dos['level']:.4g} is "
                 f"{'below' if dos['level'] < bound else 'above'} {bound:.4g}"
                 + (", so the paper's guarantee does not apply (the condition is sufficient, not necessary)."
                    if dos["level"] >= bound else "."))
    return count + tail.rstrip(".") + "." + level


def run_example(example):
    """Simulate ``example`` and build its report: returns ``(trace, report_dict, design_report)``."""
    trace = _run(example.scenario, example.dos, example.steps)
    design, err = _design(example)
    return trace, build_report(example, trace, design, err), design
