"""The packet-loss models of :mod:`qcdos.loss` and the link order they draw in.

:class:`LossModel` is the base class (``drops(scenario, steps, seed)``, and
``|`` for a union); :class:`IidLoss`, :class:`GilbertElliott`,
:class:`ReceiverDown`, :class:`ExplicitDrops` and :class:`LossUnion` realise
drops arrays in the format :mod:`qcdos.loss` describes, drawing per directed
link in the order of :func:`directed_links`. Import them from
:mod:`qcdos.loss`, which re-exports them and checks what they return
(:func:`qcdos.loss.realise`). NumPy only (the NumPy reference model may use it).
"""

from __future__ import annotations

import abc
import numbers

import numpy as np

from ._util import check_integer, check_scenario
from .errors import ConfigError
from .scenario import Scenario

__all__ = ["LossModel", "IidLoss", "GilbertElliott", "ReceiverDown", "ExplicitDrops", "LossUnion",
           "directed_links"]

#: Uniform draws per block of instants are capped at about this many numbers,
#: so that a long run on a large graph never allocates steps x links doubles.
_DRAW_BLOCK = 1 << 20


def _probability(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not 0.0 <= float(value) <= 1.0:
        raise ConfigError(name, f"expected a probability in [0, 1], got {value!r}")
    return float(value)


def _generator(seed) -> np.random.Generator:
    """``seed`` as a Generator: an existing Generator is used as is (draws continue from its state)."""
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed < 2**64:
        raise ConfigError("seed", f"expected an integer in [0, 2^64) or a numpy Generator, got {seed!r}")
    return np.random.default_rng(int(seed))


def directed_links(scenario: Scenario) -> np.ndarray:
    """The directed links of a scenario, in the order every model draws them.

    Parameters
    ----------
    scenario : Scenario
        The network.

    Returns
    -------
    ndarray of int64, shape (E, 2)
        Rows ``(sender, receiver)``, sorted by receiver, then sender: the
        order of :meth:`Scenario.adjacency_lists` (receiver i's slots are its
        neighbours j in ascending order). E is twice the number of edges.
    """
    indptr, indices, _ = check_scenario(scenario).adjacency_lists()
    receivers = np.repeat(np.arange(scenario.N, dtype=np.int64), np.diff(indptr))
    return np.stack([np.asarray(indices, dtype=np.int64), receivers], axis=1)


def _rows(k: np.ndarray, link_ids: np.ndarray, links: np.ndarray) -> np.ndarray:
    """Drops array from instants and link indices (links in directed_links order)."""
    out = np.empty((k.size, 3), dtype=np.int64)
    out[:, 0] = k
    out[:, 1:] = links[link_ids]
    return out


def _sorted_unique(drops: np.ndarray) -> np.ndarray:
    """Rows sorted by (k, receiver, sender), duplicates removed."""
    if drops.shape[0] == 0:
        return np.zeros((0, 3), dtype=np.int64)
    order = np.lexsort((drops[:, 1], drops[:, 2], drops[:, 0]))
    d = drops[order]
    keep = np.ones(d.shape[0], dtype=bool)
    keep[1:] = np.any(d[1:] != d[:-1], axis=1)
    return np.ascontiguousarray(d[keep])


# --------------------------------------------------------------------------- models


class LossModel(abc.ABC):
    """Base class of the loss models: ``drops(scenario, steps, seed)`` gives a realisation.

    Models combine with ``|`` into a :class:`LossUnion`.
    """

    @abc.abstractmethod
    def drops(self, scenario: Scenario, steps: int, seed=0) -> np.ndarray:
        """The lost packets of a run.

        Parameters
        ----------
        scenario : Scenario
            The network (its directed links).
        steps : int
            Instants 1..steps can lose packets.
        seed : int or numpy.random.Generator
            Seed of ``numpy.random.default_rng``, or a Generator whose draws
            continue (deterministic models ignore it).

        Returns
        -------
        ndarray of int64, shape (M, 3)
            Rows ``(k, sender, receiver)``, sorted by (k, receiver, sender),
            unique.
        """
        # Abstract: IidLoss, GilbertElliott, ReceiverDown, ExplicitDrops and LossUnion define it
        # (abc refuses to instantiate a subclass that does not).

    def __or__(self, other: "LossModel") -> "LossUnion":
        if not isinstance(other, LossModel):
            return NotImplemented
        return LossUnion(self, other)


class IidLoss(LossModel):
    """Independent per-packet loss: each directed link loses each packet with probability ``p``.

    Parameters
    ----------
    p : float in [0, 1]
        Loss probability of one packet on one link at one instant.

    Notes
    -----
    Draw order: one uniform number in [0, 1) per instant k = 1..steps and per
    directed link, instant-major, links in :func:`directed_links` order
    (receiver, then sender); the packet is lost when the number is < ``p``.
    The draws do not depend on the DoS, so a seed loses the same packets
    whatever the attacker does (drops at jammed instants change nothing).
    """

    def __init__(self, p: float):
        self.p = _probability("p", p)

    def __repr__(self) -> str:
        return f"IidLoss(p={self.p!r})"

    def drops(self, scenario: Scenario, steps: int, seed=0) -> np.ndarray:
        scenario, steps = check_scenario(scenario), check_integer("steps", steps, 0)
        rng = _generator(seed)
        links = directed_links(scenario)
        E = links.shape[0]
        parts = []
        block = max(1, _DRAW_BLOCK // max(E, 1))
        for k0 in range(1, steps + 1, block):
            nk = min(block, steps + 1 - k0)
            # rng.random((nk, E)) is the same stream as nk calls rng.random(E)
            kk, ll = np.nonzero(rng.random((nk, E)) < self.p)
            parts.append(_rows(kk.astype(np.int64) + k0, ll, links))
        return np.concatenate(parts) if parts else np.zeros((0, 3), dtype=np.int64)


class GilbertElliott(LossModel):
    """Bursty loss: a two-state (good/bad) Markov chain per directed link.

    Parameters
    ----------
    p_good_to_bad : float in [0, 1]
        Probability that a link in the good state is bad at the next instant.
    p_bad_to_good : float in [0, 1]
        Probability that a bad link is good at the next instant.
    loss_good : float in [0, 1], default 0
        Loss probability of a packet while the link is good.
    loss_bad : float in [0, 1], default 1
        Loss probability while the link is bad.
    start : {"stationary", "good"}, default "stationary"
        State of every link at instant 1: drawn from the chain's stationary
        distribution (bad with probability ``p_good_to_bad / (p_good_to_bad +
        p_bad_to_good)``, good if both are 0), or good.

    Notes
    -----
    The mean burst (bad run) length is ``1 / p_bad_to_good`` instants and the
    long-run loss rate ``pi_bad * loss_bad + (1 - pi_bad) * loss_good``.

    Draw order, for k = 1..steps: one uniform per directed link (in
    :func:`directed_links` order) for the state (at k = 1 the initial state:
    bad when the number is < pi_bad; skipped with ``start="good"``; later the
    transition from k-1: good -> bad when < p_good_to_bad, bad -> good when
    < p_bad_to_good), then one uniform per link for the packet (lost when <
    the state's loss probability).
    """

    def __init__(self, p_good_to_bad: float, p_bad_to_good: float, loss_good: float = 0.0,
                 loss_bad: float = 1.0, start: str = "stationary"):
        self.p_good_to_bad = _probability("p_good_to_bad", p_good_to_bad)
        self.p_bad_to_good = _probability("p_bad_to_good", p_bad_to_good)
        self.loss_good = _probability("loss_good", loss_good)
        self.loss_bad = _probability("loss_bad", loss_bad)
        if start not in ("stationary", "good"):
            raise ConfigError("start", f"expected 'stationary' or 'good', got {start!r}")
        self.start = start

    def __repr__(self) -> str:
        return (f"GilbertElliott(p_good_to_bad={self.p_good_to_bad!r}, p_bad_to_good={self.p_bad_to_good!r}, "
                f"loss_good={self.loss_good!r}, loss_bad={self.loss_bad!r}, start={self.start!r})")

    @property
    def stationary_bad(self) -> float:
        """Long-run fraction of instants a link spends in the bad state."""
        total = self.p_good_to_bad + self.p_bad_to_good
        return 0.0 if total == 0.0 else self.p_good_to_bad / total

    @property
    def loss_rate(self) -> float:
        """Long-run fraction of packets lost."""
        b = self.stationary_bad
        return b * self.loss_bad + (1.0 - b) * self.loss_good

    def drops(self, scenario: Scenario, steps: int, seed=0) -> np.ndarray:
        scenario, steps = check_scenario(scenario), check_integer("steps", steps, 0)
        rng = _generator(seed)
        links = directed_links(scenario)
        E = links.shape[0]
        bad = np.zeros(E, dtype=bool)
        ks, ids = [], []
        for k in range(1, steps + 1):
            if k == 1:
                if self.start == "stationary":
                    bad = rng.random(E) < self.stationary_bad
            else:
                u = rng.random(E)
                bad = np.where(bad, ~(u < self.p_bad_to_good), u < self.p_good_to_bad)
            lost = np.flatnonzero(rng.random(E) < np.where(bad, self.loss_bad, self.loss_good))
            if lost.size:
                ks.append(np.full(lost.size, k, dtype=np.int64))
                ids.append(lost)
        if not ks:
            return np.zeros((0, 3), dtype=np.int64)
        return _rows(np.concatenate(ks), np.concatenate(ids), links)


class ReceiverDown(LossModel):
    """One agent's radio is down: every packet to ``receiver`` is lost for ``start <= k < stop``.

    Parameters
    ----------
    receiver : int
        The agent (0-based) that hears nothing.
    start, stop : int
        First instant down (>= 1) and first instant up again (>= start);
        instants beyond the run are ignored.

    Notes
    -----
    Deterministic: the seed is not used. The agent still transmits, so its
    neighbours hear it while it hears none of them (outside the paper's
    model: they succeed, it is jammed).
    """

    def __init__(self, receiver: int, start: int, stop: int):
        self.receiver = check_integer("receiver", receiver, 0)
        self.start = check_integer("start", start, 1)
        self.stop = check_integer("stop", stop)
        if self.stop < self.start:
            raise ConfigError("stop", f"expected stop >= start = {self.start}, got {self.stop}")

    def __repr__(self) -> str:
        return f"ReceiverDown(receiver={self.receiver}, start={self.start}, stop={self.stop})"

    def drops(self, scenario: Scenario, steps: int, seed=0) -> np.ndarray:
        scenario, steps = check_scenario(scenario), check_integer("steps", steps, 0)
        if self.receiver >= scenario.N:
            raise ConfigError("receiver", f"agent {self.receiver} does not exist (N = {scenario.N})")
        indptr, indices, _ = scenario.adjacency_lists()
        senders = np.asarray(indices[indptr[self.receiver]:indptr[self.receiver + 1]], dtype=np.int64)
        ks = np.arange(self.start, min(self.stop, steps + 1), dtype=np.int64)
        out = np.empty((ks.size * senders.size, 3), dtype=np.int64)
        out[:, 0] = np.repeat(ks, senders.size)
        out[:, 1] = np.tile(senders, ks.size)
        out[:, 2] = self.receiver
        return out


class ExplicitDrops(LossModel):
    """A given list of lost packets, for targeted tests.

    Parameters
    ----------
    drops : iterable of (k, sender, receiver)
        Each triple: instant k >= 1, the sending agent and the receiving
        agent (integers). Order and repetitions do not matter: the
        realisation is sorted and unique.

    Raises
    ------
    ConfigError
        ``"drops"``, naming the first triple that is not three integers or
        has k < 1 or a negative agent. Whether the link exists and k <= steps
        is checked when the model is realised for a scenario (also naming the
        triple).

    Notes
    -----
    Deterministic: the seed is not used.
    """

    def __init__(self, drops):
        rows = []
        try:
            items = list(drops)
        except TypeError:
            raise ConfigError("drops", f"expected an iterable of (k, sender, receiver), got {drops!r}") from None
        for m, triple in enumerate(items):
            try:
                t = tuple(triple)
            except TypeError:
                raise ConfigError("drops", f"entry {m} {triple!r}: expected (k, sender, receiver)") from None
            if len(t) != 3 or any(isinstance(v, bool) or not isinstance(v, numbers.Integral) for v in t):
                raise ConfigError("drops", f"entry {m} {triple!r}: expected three integers (k, sender, receiver)")
            k, s, r = (int(v) for v in t)
            if k < 1:
                raise ConfigError("drops", f"entry {m} {t}: instant k must be >= 1")
            if s < 0 or r < 0:
                raise ConfigError("drops", f"entry {m} {t}: agents are numbered from 0")
            if s == r:
                raise ConfigError("drops", f"entry {m} {t}: an agent does not send to itself")
            rows.append((k, s, r))
        self.rows = tuple(rows)

    def __repr__(self) -> str:
        return f"ExplicitDrops({list(self.rows)!r})"

    def drops(self, scenario: Scenario, steps: int, seed=0) -> np.ndarray:
        scenario, steps = check_scenario(scenario), check_integer("steps", steps, 0)
        for m, (k, s, r) in enumerate(self.rows):
            if k > steps:
                raise ConfigError("drops", f"entry {m} {(k, s, r)}: instant k must be <= steps = {steps}")
            if s >= scenario.N or r >= scenario.N:
                raise ConfigError("drops", f"entry {m} {(k, s, r)}: agents must be in 0..{scenario.N - 1}")
            indptr, indices, _ = scenario.adjacency_lists()
            if s not in indices[indptr[r]:indptr[r + 1]]:
                raise ConfigError("drops", f"entry {m} {(k, s, r)}: agent {s} is not a neighbour of agent {r}")
        arr = np.array(self.rows, dtype=np.int64).reshape(-1, 3)
        return _sorted_unique(arr)


class LossUnion(LossModel):
    """A packet is lost when any of the member models loses it.

    Parameters
    ----------
    *models : LossModel
        At least one.

    Notes
    -----
    The members draw from one Generator, in the order given (so
    ``IidLoss(p) | ReceiverDown(...)`` realises the i.i.d. part exactly as
    ``IidLoss(p)`` alone with the same seed).
    """

    def __init__(self, *models: LossModel):
        if not models:
            raise ConfigError("models", "expected at least one loss model")
        flat = []
        for m, model in enumerate(models):
            if not isinstance(model, LossModel):
                raise ConfigError("models", f"entry {m}: expected a LossModel, got {type(model).__name__}")
            flat.extend(model.models if isinstance(model, LossUnion) else (model,))
        self.models = tuple(flat)

    def __repr__(self) -> str:
        return " | ".join(repr(m) for m in self.models)

    def drops(self, scenario: Scenario, steps: int, seed=0) -> np.ndarray:
        rng = _generator(seed)
        parts = [m.drops(scenario, steps, rng) for m in self.models]
        return _sorted_unique(np.concatenate(parts))
