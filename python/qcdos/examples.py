"""The two numerical examples of the paper's Section IV, with every open choice stated.

:func:`paper_general_neutral` is a third, not in the paper: the general example
with its unstable mode made neutral, for studies over long horizons.

The paper prints the dynamics, gains, zoom factors, quantizer range and the
DoS statistics it generated, but not the graph, the initial states, θ0, σ,
C_x0 or the DoS signal itself. :func:`paper_general` and :func:`paper_scalar`
fill those in with the values below and return an :class:`Example`: the
:class:`~qcdos.scenario.Scenario`, its :class:`~qcdos.dos.DosSchedule` and the
horizon. ``docs/reproduce.md`` says how the values were chosen and what they give.

Choices (both examples)
-----------------------
* Graph: the star on 4 agents (agent 0 the hub), Laplacian spectrum
  {0, 1, 1, 4}; it reproduces the printed ρ(J) = 0.8146 and 0.66.
* Initial states: fixed, hand-picked numbers with ||x_i(0)||_inf <= 1, so
  C_x0 = 1 (exactly attained).
* σ = 0.5, so the transmitted value 2σ·z equals the index z and the bottom
  panel of the figures reads directly as the quantizer range used.
* θ0: only the product θ0·σ/C_x0 matters for the indices (the scheme is
  scale-invariant). It was picked from a sweep over seeds 0–49 of the DoS
  generator (not a seed search): θ0·σ = 0.4 gave the fewest general-example
  runs with an overflow at R = 5 (7 of 50), θ0·σ = 0.5 the fewest scalar
  runs with an overflow at R = 19 (3 of 50).
* DoS: :func:`qcdos.dos.random_schedule` with ``placement="continuous"`` (the
  default; arbitrary real start times, as a physical jammer), ``delta_t=Δ``
  (so h_0 >= Δ) and the given seed, default 0. The seed is never tuned.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .dos import DosSchedule, random_schedule
from ._util import check_integer
from .errors import ConfigError
from .scenario import Scenario

__all__ = ["Example", "STAR_LAPLACIAN", "paper_general", "paper_general_neutral", "paper_scalar"]

#: Star graph on 4 agents (hub 0); spectrum {0, 1, 1, 4}.
STAR_LAPLACIAN = np.array([[3.0, -1.0, -1.0, -1.0],
                           [-1.0, 1.0, 0.0, 0.0],
                           [-1.0, 0.0, 1.0, 0.0],
                           [-1.0, 0.0, 0.0, 1.0]])

#: Initial states of the general example (4 agents x 2 states), ||.||_inf <= 1.
GENERAL_X0 = np.array([[1.0, -0.6], [-0.8, 0.9], [0.5, 1.0], [-1.0, -0.4]])

#: Initial states of the scalar example (4 agents), |.| <= 1.
SCALAR_X0 = np.array([1.0, -0.6, 0.3, -0.9])


@dataclass(frozen=True, eq=False)
class Example:
    """A scenario with its DoS signal and horizon, ready to simulate.

    Attributes
    ----------
    name : str
        Short name (``"paper_general"``...), used for file names.
    scenario : Scenario
    dos : DosSchedule
    steps : int
        Instants simulated after k = 0 (``round(horizon / Δ)``).
    horizon : float
        Seconds; the DoS statistics are averaged over [0, horizon].
    C_x0 : float
        Bound ||x_i(0)||_inf <= C_x0 given to the design calculator.
    description : str
        One paragraph: what the example is and which choices were made.
    dos_spec : dict
        How the DoS was generated (kind, seed, targets, placement...).
    """

    name: str
    scenario: Scenario
    dos: DosSchedule
    steps: int
    horizon: float
    C_x0: float
    description: str = ""
    dos_spec: dict = field(default_factory=dict)


def paper_general(seed: int = 0) -> Example:
    """Section IV, first example: 4 second-order agents with an observer, 10 s.

    DoS: 15 bursts, |Ξ(0, 10)| = 1.9 s (level Δ/τ_D + 1/T = 0.34), random
    with ``seed``. θ0 = 0.8, σ = 0.5, R = 5, C_x0 = 1.
    """
    dt, horizon = 0.1, 10.0
    sc = Scenario(
        A=[[1.1162, 0.1109], [0.2218, 1.1162]],
        B=[[0.1052, 0.0053], [0.0, 0.1052]],
        C=[[1.0, 2.0]],
        K=np.diag([4.2, 4.2]),
        F=[[0.2757], [0.2134]],
        laplacian=STAR_LAPLACIAN,
        x0=GENERAL_X0,
        gamma1=0.85, gamma2=1.4, theta0=0.8, sigma=0.5, R=5, delta_t=dt,
        name="paper_general",
    )
    spec = {"kind": "random", "n_intervals": 15, "jammed_time": 1.9, "seed": int(seed),
            "placement": "continuous"}
    dos = random_schedule(horizon, 15, 1.9, int(seed), delta_t=dt, placement="continuous")
    return Example("paper_general", sc, dos, int(round(horizon / dt)), horizon, 1.0,
                   "Paper Sec. IV general example: N=4 (star, spectrum {0,1,1,4}), n=2, observer F, "
                   f"K=diag(4.2,4.2), gamma1=0.85, gamma2=1.4, R=5; theta0=0.8, sigma=0.5, C_x0=1; "
                   f"random DoS (15 bursts, 1.9 s in 10 s, continuous placement, seed {int(seed)}).",
                   spec)


def paper_general_neutral(seed: int = 0, horizon: float = 30.0) -> Example:
    """The general example with its unstable mode made neutral, for long horizons.

    The paper's general example cannot be judged beyond about 9 s: its common
    mode grows like ρ(A)^k = 1.273^k while the disagreement δ shrinks, and from
    instant 89 (about 110 with the paper's DoS) double no longer resolves δ
    against the states (``Trace.resolution_lost``). This variant keeps everything of
    :func:`paper_general` (graph, B, C, F, x0, γ1 = 0.85, γ2 = 1.4, θ0, σ,
    R = 5) except:

    * ``A / ρ(A)``: the same eigenvectors, eigenvalues 1 and 0.7536, so the
      common mode neither grows nor decays and δ stays resolved at any horizon;
    * ``K = design.consensus_gain(A / ρ(A), B, L)`` (ρ(J) = 0.6): the paper's
      K = 4.2·I is not a consensus gain for this A (ρ(J) = 0.891 > γ1), and the
      same design applied to the paper's A gives [[4.20, 0.21], [0.84, 4.24]],
      close to the paper's;
    * the DoS keeps the paper's density over ``horizon``: round(1.5·horizon)
      bursts and 0.19·horizon seconds jammed (15 and 1.9 s per 10 s), random
      with ``seed`` as in :func:`paper_general`.

    Parameters
    ----------
    seed : int
        Seed of the DoS generator.
    horizon : float
        Seconds, a multiple of Δ = 0.1 s in [1, 10^6]. Default 30 s (300 instants).

    Returns
    -------
    Example
    """
    from .design import consensus_gain, spectral_radius  # here: `import qcdos` does not load the design calculator

    dt = 0.1
    seed = check_integer("seed", seed, 0)
    if isinstance(horizon, bool) or not isinstance(horizon, (int, float, np.integer, np.floating)) \
            or not np.isfinite(horizon) or not 1.0 <= float(horizon) <= 1e6:
        raise ConfigError("horizon", f"expected a number of seconds in [1, 1e6], got {horizon!r}")
    steps = int(round(float(horizon) / dt))
    if abs(steps * dt - float(horizon)) > 1e-9 * max(1.0, float(horizon)):
        raise ConfigError("horizon", f"expected a multiple of delta_t = {dt}, got {horizon!r}")
    base = paper_general(seed).scenario
    A = base.A / spectral_radius(base.A)
    K = consensus_gain(A, base.B, base.laplacian)
    sc = Scenario(A=A, B=base.B, C=base.C, K=K, F=base.F, laplacian=STAR_LAPLACIAN, x0=GENERAL_X0,
                  gamma1=base.gamma1, gamma2=base.gamma2, theta0=base.theta0, sigma=base.sigma, R=base.R,
                  delta_t=dt, name="paper_general_neutral")
    bursts, jammed = int(round(1.5 * float(horizon))), 0.19 * float(horizon)
    spec = {"kind": "random", "n_intervals": bursts, "jammed_time": jammed, "seed": seed,
            "placement": "continuous"}
    dos = random_schedule(float(horizon), bursts, jammed, seed, delta_t=dt, placement="continuous")
    return Example("paper_general_neutral", sc, dos, steps, float(horizon), 1.0,
                   "Paper Sec. IV general example with A scaled to rho(A) = 1 (A / 1.2730) and K from "
                   "design.consensus_gain (rho(J) = 0.6); everything else as paper_general; random DoS at the "
                   f"paper's density ({bursts} bursts, {jammed:g} s in {float(horizon):g} s, seed {seed}).",
                   spec)


def paper_scalar(seed: int = 0) -> Example:
    """Section IV, scalar example: 4 agents x(k+1) = 1.1 x(k) + u(k), state measured, 25 s.

    DoS: 28 bursts, |Ξ(0, 25)| = 20.5 s (level 0.932), random with ``seed``.
    θ0 = 1, σ = 0.5, R = 19, C_x0 = 1. About 82% of the instants are jammed,
    right at the edge of what even unquantized consensus survives (0.813);
    see ``docs/reproduce.md``.
    """
    dt, horizon = 0.1, 25.0
    sc = Scenario(A=1.1, B=1.0, C=1.0, K=0.44, F=None, laplacian=STAR_LAPLACIAN, x0=SCALAR_X0,
                  gamma1=0.67, gamma2=1.0962, theta0=1.0, sigma=0.5, R=19, delta_t=dt,
                  name="paper_scalar")
    spec = {"kind": "random", "n_intervals": 28, "jammed_time": 20.5, "seed": int(seed),
            "placement": "continuous"}
    dos = random_schedule(horizon, 28, 20.5, int(seed), delta_t=dt, placement="continuous")
    return Example("paper_scalar", sc, dos, int(round(horizon / dt)), horizon, 1.0,
                   "Paper Sec. IV scalar example: N=4 (star), a=1.1, b=1, K=0.44, state measured, "
                   "gamma1=0.67, gamma2=1.0962, R=19; theta0=1, sigma=0.5, C_x0=1; random DoS "
                   f"(28 bursts, 20.5 s in 25 s, continuous placement, seed {int(seed)}).",
                   spec)
