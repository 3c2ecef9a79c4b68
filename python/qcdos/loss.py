"""Packet-loss models: which packets of which links are lost at which instants.

The paper's DoS is global: an instant is jammed for every link or for none.
A real radio also loses single packets. A *loss realisation* is the array
``drops`` that both simulator backends consume (``qcdos.simulate(loss=...)``):

* int64, shape (M, 3), rows ``(k, sender, receiver)``: "the packet that
  ``sender`` sends to ``receiver`` at instant k is lost";
* sorted by (k, receiver, sender), no repeated row;
* ``1 <= k <= steps`` and ``(sender, receiver)`` a directed link of the
  scenario (``sender`` is a neighbour of ``receiver``).

Drops at a globally jammed instant are allowed; they change nothing (nothing
is delivered then anyway) and the simulators do not count them as losses.

The models here turn ``(scenario, steps, seed)`` into such an array:

* :class:`IidLoss` -- every directed link loses each packet independently
  with probability ``p``;
* :class:`GilbertElliott` -- bursty loss, one two-state (good/bad) Markov
  chain per directed link;
* :class:`ReceiverDown` -- one agent's radio is down for an interval: every
  packet to it is lost;
* :class:`ExplicitDrops` -- a given list of ``(k, sender, receiver)`` drops;
* :class:`LossUnion` (also ``model_a | model_b``) -- a packet is lost when
  any member loses it.

Random models draw from a :class:`numpy.random.Generator`
(``numpy.random.default_rng(seed)`` when given an integer seed). The draw
order is part of each model's documentation, so a realisation is reproducible
from the seed alone. The models and :func:`directed_links` live in
:mod:`qcdos.loss_models` and are re-exported here; this module holds the
checks of a drops array and :func:`realise`. Both use NumPy only (the NumPy
reference model may use them).
"""

from __future__ import annotations

import numbers

import numpy as np

from ._util import check_integer, check_scenario
from .errors import ConfigError
from .loss_models import ExplicitDrops, GilbertElliott, IidLoss, LossModel, LossUnion, ReceiverDown, directed_links
from .scenario import Scenario

__all__ = ["LossModel", "IidLoss", "GilbertElliott", "ReceiverDown", "ExplicitDrops", "LossUnion",
           "directed_links", "check_drops", "realise", "EMPTY_DROPS"]

#: The empty realisation (no packet lost).
EMPTY_DROPS = np.zeros((0, 3), dtype=np.int64)
EMPTY_DROPS.flags.writeable = False


def check_drops(drops, scenario: Scenario, steps: int, name: str = "drops") -> np.ndarray:
    """Validate a loss realisation and return it as a read-only int64 array.

    Parameters
    ----------
    drops : array_like of int, shape (M, 3)
        Rows ``(k, sender, receiver)`` as described in the module docstring.
    scenario : Scenario
        The network whose links the rows must name.
    steps : int
        Last instant of the run.
    name : str
        Argument named in the errors (``"drops"`` or ``"loss"``).

    Returns
    -------
    ndarray of int64, shape (M, 3)
        A C-contiguous, read-only copy.

    Raises
    ------
    ConfigError
        Naming ``name`` and the first offending row: not an integer array of
        shape (M, 3), an instant outside 1..steps, a pair that is not a
        directed link, rows not sorted by (k, receiver, sender) or repeated.
    """
    scenario = check_scenario(scenario)
    steps = check_integer("steps", steps, 0)
    arr = np.asarray(drops)
    if arr.size == 0 and arr.ndim <= 2 and (arr.ndim < 2 or arr.shape[-1] in (0, 3)):
        return EMPTY_DROPS
    if arr.dtype == np.bool_ or not np.issubdtype(arr.dtype, np.integer):
        raise ConfigError(name, f"expected an integer array of rows (k, sender, receiver), got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ConfigError(name, f"expected shape (M, 3), rows (k, sender, receiver), got {arr.shape}")
    arr = np.array(arr, dtype=np.int64)
    k, s, r = arr[:, 0], arr[:, 1], arr[:, 2]
    bad = np.flatnonzero((k < 1) | (k > steps))
    if bad.size:
        raise ConfigError(name, f"row {int(bad[0])} {tuple(arr[bad[0]].tolist())}: instant k must be in "
                                f"1..{steps}")
    N = scenario.N
    bad = np.flatnonzero((s < 0) | (s >= N) | (r < 0) | (r >= N))
    if bad.size:
        raise ConfigError(name, f"row {int(bad[0])} {tuple(arr[bad[0]].tolist())}: agents must be in 0..{N - 1}")
    indptr, indices, _ = scenario.adjacency_lists()
    # link id of each row: the position of sender s among receiver r's sorted neighbours
    hi = indptr[r + 1]
    pos = _link_positions(indptr, indices, s, r)
    found = (pos < hi) & (indices[np.minimum(pos, indices.size - 1)] == s)
    bad = np.flatnonzero(~found)
    if bad.size:
        row = tuple(arr[bad[0]].tolist())
        raise ConfigError(name, f"row {int(bad[0])} {row}: agent {row[1]} is not a neighbour of agent {row[2]} "
                                f"(no link {row[1]} -> {row[2]})")
    if arr.shape[0] > 1:
        key = (k * N + r) * N + s
        bad = np.flatnonzero(np.diff(key) <= 0)
        if bad.size:
            m = int(bad[0]) + 1
            what = "repeats" if key[m] == key[m - 1] else "is out of order (rows must be sorted by k, receiver, " \
                                                           "sender)"
            raise ConfigError(name, f"row {m} {tuple(arr[m].tolist())} {what}")
    arr.flags.writeable = False
    return arr


def _link_positions(indptr, indices, s, r) -> np.ndarray:
    """Vectorised position of sender s in receiver r's neighbour list (indices sorted per row)."""
    # Sort key receiver*N + sender is increasing along the CSR arrays.
    N = indptr.size - 1
    receivers = np.repeat(np.arange(N, dtype=np.int64), np.diff(indptr))
    keys = receivers * N + indices
    return np.searchsorted(keys, r * N + s)


def link_ids(drops: np.ndarray, scenario: Scenario) -> np.ndarray:
    """Index of each drop's link in :func:`directed_links` order (drops already checked)."""
    indptr, indices, _ = scenario.adjacency_lists()
    return _link_positions(indptr, indices, drops[:, 1], drops[:, 2])


def realise(loss, scenario: Scenario, steps: int, seed=0, name: str = "loss") -> np.ndarray:
    """A loss model or a drops array as a validated drops array.

    Parameters
    ----------
    loss : LossModel, array_like of shape (M, 3), or None
        A model is realised with ``seed``; an array is checked
        (:func:`check_drops`); None means no loss.
    scenario : Scenario
    steps : int
    seed : int or numpy.random.Generator
        For random models.
    name : str
        Argument named in the errors.

    Returns
    -------
    ndarray of int64, shape (M, 3)
    """
    if loss is None:
        return EMPTY_DROPS
    if isinstance(loss, LossModel):
        return check_drops(loss.drops(scenario, steps, seed), scenario, steps, name)
    if isinstance(loss, (str, bytes, numbers.Number)):
        raise ConfigError(name, f"expected a loss model or an array of rows (k, sender, receiver), got {loss!r}")
    return check_drops(loss, scenario, steps, name)


