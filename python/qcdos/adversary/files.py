"""Attack files: the ``qcdos attack CONFIG.toml`` configuration, the saved worst schedule, the report.

An attack file names a scenario file and adds three tables::

    scenario = "paper_general.toml"   # relative to this file; its [dos] is not used
    name = "attack_paper_general"
    steps = 100                       # default: the scenario's
    mode = "shared"                   # or "faithful", "unquantized"

    [budget]                          # either a jammed fraction ...
    fraction = 0.19
    # ... or the paper's budget: eta = 4.0, tau_D = 0.667, kappa = 0.5, T = 5.26 (seconds)

    [attack]
    objective = "saturation"          # "disagreement", "saturation" or "time"
    closed_loop = true                # the attacker sees the state
    seed = 0
    max_period = 20                   # the search's effort (qcdos.adversary.Effort)
    population = 512
    generations = 6
    x0_samples = 8                    # open loop only
    local_steps = 2                   # steepest-ascent steps at the end
    burst_stride = 1                  # single bursts start every ... instants
    periodic = true                   # run the periodic stage

    [random]                          # random DoS at the same budget, for comparison
    seeds = 200
    burst = 1.2667

The worst schedule is saved as ``worst.toml`` (its jammed instants, budget,
objective and scores: :func:`load_schedule` reads it back) and ``worst.npz``
(the mask and the trace of its replay with :func:`qcdos.simulate`).
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .budget import Budget
from .objectives import OBJECTIVES, objective_label
from .search import AttackResult, Effort, attack, compare_random, replay

__all__ = ["AttackSpec", "load_attack", "run_attack_file", "save_schedule", "load_schedule"]

_TOP = {"scenario", "name", "steps", "mode", "budget", "attack", "random", "description"}
_ATTACK = {"objective", "closed_loop", "seed", "max_period", "population", "generations", "elite", "x0_samples",
           "threads", "threshold", "periodic", "burst_stride", "local_steps"}


@dataclass
class AttackSpec:
    """A parsed attack file."""

    name: str
    example: object
    steps: int
    mode: str
    budget: Budget
    objective: str
    closed_loop: bool
    effort: Effort
    threshold: float
    random_seeds: int
    random_burst: float


def load_attack(path) -> AttackSpec:
    """Read and validate an attack file (every bad key or value: ``ConfigError`` naming it)."""
    from ..config import load_config

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError("config", f"{path}: cannot read ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("config", f"{path}: not valid TOML ({exc})") from None
    unknown = sorted(set(data) - _TOP)
    if unknown:
        raise ConfigError(unknown[0], f"{path}: unknown key (keys: {', '.join(sorted(_TOP))})")
    if "scenario" not in data or not isinstance(data["scenario"], str):
        raise ConfigError("scenario", f"{path}: expected the path of a scenario file")
    example = load_config(path.parent / data["scenario"])
    steps = data.get("steps", example.steps)
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ConfigError("steps", f"{path}: expected an integer >= 1, got {steps!r}")
    mode = data.get("mode", "shared")
    if mode not in ("shared", "faithful", "unquantized"):
        raise ConfigError("mode", f"{path}: expected 'shared', 'faithful' or 'unquantized', got {mode!r}")
    b = data.get("budget")
    if not isinstance(b, dict):
        raise ConfigError("budget", f"{path}: expected a [budget] table")
    dt = example.scenario.delta_t
    if set(b) == {"fraction"}:
        budget = Budget.fraction(b["fraction"], steps, dt)
    elif set(b) == {"eta", "tau_D", "kappa", "T"}:
        budget = Budget.paper(b["eta"], b["tau_D"], b["kappa"], b["T"], steps, dt)
    else:
        raise ConfigError("budget", f"{path}: expected either 'fraction' or all of 'eta', 'tau_D', 'kappa', 'T'; "
                                    f"got {sorted(b)}")
    a = data.get("attack", {})
    if not isinstance(a, dict):
        raise ConfigError("attack", f"{path}: expected a table")
    unknown = sorted(set(a) - _ATTACK)
    if unknown:
        raise ConfigError(f"attack.{unknown[0]}", f"{path}: unknown key (keys: {', '.join(sorted(_ATTACK))})")
    objective = a.get("objective", "disagreement")
    if objective not in OBJECTIVES:
        raise ConfigError("attack.objective", f"{path}: expected one of {', '.join(OBJECTIVES)}, got {objective!r}")
    closed = a.get("closed_loop", True)
    if not isinstance(closed, bool):
        raise ConfigError("attack.closed_loop", f"{path}: expected true or false, got {closed!r}")
    kw = {k: a[k] for k in ("max_period", "population", "generations", "elite", "x0_samples", "seed", "threads",
                            "periodic", "burst_stride", "local_steps") if k in a}
    if not isinstance(kw.get("periodic", True), bool):
        raise ConfigError("attack.periodic", f"{path}: expected true or false, got {kw['periodic']!r}")
    effort = Effort(**kw)
    threshold = a.get("threshold", 1e-2)
    if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or not threshold > 0:
        raise ConfigError("attack.threshold", f"{path}: expected a number > 0, got {threshold!r}")
    r = data.get("random", {})
    if not isinstance(r, dict) or sorted(set(r) - {"seeds", "burst"}):
        raise ConfigError("random", f"{path}: expected a table with 'seeds' and 'burst'")
    seeds = r.get("seeds", 200)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 2:
        raise ConfigError("random.seeds", f"{path}: expected an integer >= 2, got {seeds!r}")
    burst = r.get("burst", 3.0)
    if isinstance(burst, bool) or not isinstance(burst, (int, float)) or not burst >= 1:
        raise ConfigError("random.burst", f"{path}: expected a number >= 1, got {burst!r}")
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name or Path(name).name != name or name in (".", ".."):
        raise ConfigError("name", f"{path}: expected a plain file name, got {name!r}")
    return AttackSpec(name, example, int(steps), mode, budget, objective, closed, effort, float(threshold),
                      int(seeds), float(burst))


def save_schedule(result: AttackResult, path) -> None:
    """Write the worst schedule as TOML (jammed instants, budget, objective, scores)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, np.integer)):
            return str(int(v))
        if isinstance(v, float):
            return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf") if not math.isnan(v) else "nan"
        return json.dumps(str(v))

    lines = ["# The worst DoS schedule found by qcdos.adversary (a search, not a proof).",
             f"objective = {value(result.objective)}", f"mode = {value(result.mode)}",
             f"closed_loop = {value(result.closed_loop)}", f"steps = {result.steps}",
             f"delta_t = {value(float(result.budget.delta_t))}",
             f"score = {value(float(result.score))}",
             "jammed = [" + ", ".join(str(k) for k in result.jammed_instants) + "]", "", "[budget]"]
    lines += [f"{k} = {value(v)}" for k, v in result.budget.to_dict().items()]
    lines += ["", "[replay]"] + [f"{k} = {value(float(v))}" for k, v in result.details.items()]
    Path(path).write_text("\n".join(lines) + "\n")


def load_schedule(path) -> np.ndarray:
    """The mask of a schedule saved by :func:`save_schedule` (shape (steps + 1,))."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError("schedule", f"{path}: cannot read ({exc})") from None
    steps, jammed = data.get("steps"), data.get("jammed")
    if not isinstance(steps, int) or not isinstance(jammed, list) or not all(
            isinstance(k, int) and 1 <= k <= steps for k in jammed):
        raise ConfigError("schedule", f"{path}: expected 'steps' and 'jammed' instants in 1..steps")
    mask = np.zeros(steps + 1, bool)
    mask[jammed] = True
    return mask


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def run_attack_file(path, out) -> dict:
    """Run an attack file: search, compare with random DoS, save and replay the worst schedule.

    Writes ``worst.toml``, ``worst.npz``, ``report.md`` and ``report.json`` to
    ``out`` and returns the report's content. The replay is checked: the
    saved schedule, read back and simulated with :func:`qcdos.simulate`, must
    give the trace the search scored, bit for bit.
    """
    from ..batch import simulate_many

    spec = load_attack(path)
    sc = spec.example.scenario
    out = Path(out)
    result = attack(sc, spec.budget, spec.objective, mode=spec.mode, closed_loop=spec.closed_loop,
                    effort=spec.effort, C_x0=spec.example.C_x0, threshold=spec.threshold)
    rnd = compare_random(result, sc, spec.random_seeds, burst=spec.random_burst, C_x0=spec.example.C_x0,
                         threshold=spec.threshold)
    save_schedule(result, out / "worst.toml")
    mask = load_schedule(out / "worst.toml")
    trace = replay(result, sc) if np.array_equal(mask, result.mask) else None
    batch = simulate_many(sc, mask[None, :], spec.steps, mode=spec.mode, summary=False, threads=1)[0]
    identical = trace is not None and trace.equals(batch)
    if not identical:
        raise RuntimeError("the saved worst schedule does not replay identically")
    trace.to_npz(out / "worst.npz")
    with np.load(out / "worst.npz") as z:
        saved_mask = np.asarray(z["jammed"])
    data = {"name": spec.name, "scenario": sc.name, "attack": result.to_dict(), "replay_identical": identical,
            "saved_mask_matches": bool(np.array_equal(saved_mask, mask))}
    better = result.score > rnd["max"]
    label = objective_label(spec.objective)
    lines = [f"# {spec.name}: adversarial DoS search", "",
             f"Scenario `{sc.name}`, {spec.steps} instants, mode `{spec.mode}`, budget: {spec.budget.describe()}.",
             f"Objective: {spec.objective} ({label}); attacker {'sees the state (closed loop)' if spec.closed_loop else 'does not see the state (open loop, mean over ' + str(spec.effort.x0_samples) + ' initial states)'}.",
             "", "## Worst schedule found", "",
             f"* score **{_fmt(result.score)}** (objective units{'; log10 of the ratio' if spec.objective == 'disagreement' else ''}); "
             f"on the scenario's x0: ratio {_fmt(result.details['ratio'])}, peak |chi|/((2R+1)sigma) "
             f"{_fmt(result.details['peak'])}, overflows {int(result.details['overflows'])}, "
             f"time to consensus {int(result.details['time'])} instants",
             f"* without any DoS the same objective scores {_fmt(result.no_dos_score)}: the attack adds "
             f"{_fmt(result.score - result.no_dos_score)}",
             f"* jammed instants ({len(result.jammed_instants)}): {result.jammed_instants}",
             f"* measured by qcdos.dos: {result.verification}",
             f"* best periodic: {result.periodic.get('best')} with score {_fmt(result.periodic.get('score', float('nan')))} "
             f"({result.periodic['candidates']} periodic candidates)",
             f"* effort: {result.candidates} distinct schedules, {result.simulations} simulations, "
             f"{result.seconds:.1f} s; best score per stage {[round(h, 4) for h in result.history]}",
             f"* saved as worst.toml / worst.npz; replayed with qcdos.simulate: "
             f"{'identical bit for bit' if identical else 'DIFFERENT'}", "",
             "## Random DoS at the same budget", "",
             f"{rnd['seeds']} random schedules (bursts of mean length {rnd['burst']:g}): mean {_fmt(rnd['mean'])} "
             f"(95 % CI [{_fmt(rnd['mean_ci'][0])}, {_fmt(rnd['mean_ci'][1])}]), 95th percentile "
             f"{_fmt(rnd['quantile_95'])}, max {_fmt(rnd['max'])}; {rnd['reached']} of {rnd['seeds']} reach the "
             f"adversary's score (CI [{rnd['reached_ci'][0]:.3f}, {rnd['reached_ci'][1]:.3f}]).", "",
             f"**The adversary {'beats' if better else 'does not beat'} random DoS** on this objective: by "
             f"{_fmt(result.score - rnd['max'])} over the best random schedule and {_fmt(result.score - rnd['mean'])} "
             "over the mean.", "",
             "A search, not a proof: the worst schedule found bounds what an attacker can do from below.", ""]
    (out / "report.md").write_text("\n".join(lines))
    (out / "report.json").write_text(json.dumps(data, indent=2, default=str) + "\n")
    return data
