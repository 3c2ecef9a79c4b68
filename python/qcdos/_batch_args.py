"""Argument checks of :mod:`qcdos.batch` (not public: :func:`qcdos.batch.simulate_many`
and :func:`qcdos.batch.simulate_runs` document what they accept).

The checks both batch functions share, in their order, and the recognisers
of their list-valued and array arguments (one DoS mask per row of a 2-D
boolean array, one seed per entry, one scenario or DoS for every run).
"""

from __future__ import annotations

import collections.abc
import numbers

import numpy as np

from ._summaries import check_verdict
from ._util import STORAGES, WIRES, check_choice, check_steps, check_threads
from .errors import ConfigError
from .simulate import MODES

def check_batch_arguments(steps, mode, wire, storage, threads, threshold, divergence, allow_overflow, link_loss):
    """The argument checks :func:`simulate_runs` and :func:`simulate_many` share,
    in their order; returns the validated values in the order of the parameters."""
    steps = check_steps(steps)
    mode = check_choice("mode", mode, MODES)
    wire = check_choice("wire", wire, WIRES)
    storage = check_choice("storage", storage, STORAGES)
    threads = check_threads(threads)
    threshold, divergence, allow_overflow = check_verdict(threshold, divergence, allow_overflow)
    if isinstance(link_loss, bool) or not isinstance(link_loss, numbers.Real) or not 0.0 <= float(link_loss) <= 1.0:
        raise ConfigError("link_loss", f"expected a probability in [0, 1], got {link_loss!r}")
    link_loss = float(link_loss)
    if mode == "shared" and link_loss > 0:
        raise ConfigError("link_loss", "per-link loss needs mode='faithful'")
    if mode == "shared" and wire == "bytes":
        raise ConfigError("wire", "serialised packets exist only in mode='faithful'")
    return steps, mode, wire, storage, threads, threshold, divergence, allow_overflow, link_loss


def check_mask_rows(masks: np.ndarray, steps: int) -> None:
    """A 2-D boolean mask array (one run per row) has rows of steps + 1 instants
    and no row jammed at instant 0; the ConfigError names the first bad run."""
    if masks.shape[1] != steps + 1:
        raise ConfigError("dos", f"run 0: a boolean mask must have shape (steps+1,) = ({steps + 1},), "
                                 f"got rows of {masks.shape[1]}")
    bad = np.flatnonzero(masks[:, 0])
    if bad.size:
        raise ConfigError("dos", f"run {int(bad[0])}: mask[0] must be False: there is no transmission attempt "
                                 "at instant 0")


def mask_runs(masks: np.ndarray, steps: int) -> list:
    """For a 2-D boolean array (one mask per row): per row, the first jammed instant
    and the length in instants of every run of jammed instants, computed for all
    rows at once. ``k0 * delta_t`` and ``length * delta_t`` are then the intervals
    ``DosSchedule.from_steps(row, delta_t).intervals`` gives, bit for bit (the
    same products; from_steps' schedule keeps them as they are)."""
    check_mask_rows(masks, steps)
    padded = np.zeros((masks.shape[0], masks.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = masks
    edges = np.diff(padded, axis=1)
    rows_on, k0 = np.nonzero(edges == 1)
    _, k_end = np.nonzero(edges == -1)  # row-major: the same order of rows and runs as the starts
    cuts = np.searchsorted(rows_on, np.arange(1, masks.shape[0]))
    return list(zip(np.split(k0, cuts), np.split(k_end - k0, cuts)))


def is_mask(obj) -> bool:
    if isinstance(obj, np.ndarray):
        return obj.ndim == 1 and obj.dtype != object  # an object array holds one schedule per run
    if isinstance(obj, (list, tuple)):
        return len(obj) > 0 and all(isinstance(b, (bool, np.bool_)) for b in obj)
    return False


def as_list(value, is_single) -> list | None:
    """None if ``value`` is a single item, else the list of items: a list, tuple,
    range or other sequence, a 1-D array (seeds, an object array of schedules) or
    the rows of a 2-D array (one mask per row)."""
    if is_single(value):
        return None
    if isinstance(value, np.ndarray):
        return list(value) if value.ndim in (1, 2) else None
    if isinstance(value, collections.abc.Sequence) and not isinstance(value, (str, bytes)):
        return list(value)
    return None


def is_mask_array(obj) -> bool:
    """A 2-D boolean array: one DoS mask per run (row)."""
    return isinstance(obj, np.ndarray) and obj.ndim == 2 and obj.dtype == np.bool_


def is_single_dos(obj) -> bool:
    return obj is None or is_mask(obj) or (hasattr(obj, "jammed") and hasattr(obj, "intervals"))


def seed_array(seeds):
    """None for one seed (validated by the caller), else a uint64 array of the per-run seeds."""
    if isinstance(seeds, numbers.Integral) and not isinstance(seeds, bool):
        return None
    if isinstance(seeds, np.ndarray) and seeds.ndim == 1 and seeds.dtype.kind in "iu":
        if seeds.size and seeds.dtype.kind == "i" and int(seeds.min()) < 0:
            r = int(np.flatnonzero(seeds < 0)[0])
            raise ConfigError("seeds", f"run {r}: expected an integer in [0, 2^64), got {seeds[r]!r}")
        return np.ascontiguousarray(seeds, dtype=np.uint64)
    seq = as_list(seeds, lambda s: isinstance(s, numbers.Integral))
    if seq is None:
        raise ConfigError("seeds", f"expected an integer or a sequence of integers, got {seeds!r}")
    for r, s in enumerate(seq):
        if isinstance(s, (bool, np.bool_)) or not isinstance(s, numbers.Integral) or not 0 <= s < 2**64:
            raise ConfigError("seeds", f"run {r}: expected an integer in [0, 2^64), got {s!r}")
    return np.array([int(s) for s in seq], dtype=np.uint64)
