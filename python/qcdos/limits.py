"""Memory limit: large requests are estimated and refused before anything is allocated.

A simulation trace holds ``(steps + 1) x N`` rows of every recorded field, a
DoS mask ``steps + 1`` flags, a periodic schedule one row per period. A typo
in a TOML file (``steps = 10**12``, ``period = 1e-9``) or an oversized call
would otherwise start allocating and end, after a long wait, in a bare
:class:`MemoryError` (or an out-of-memory kill). Every such entry point
estimates the bytes it needs first and raises
:class:`~qcdos.errors.ConfigError` naming the field and the number when the
estimate is above the limit:

* the default limit is :data:`DEFAULT_MAX_MEMORY` = 4 GiB (a fixed number, so
  that what is accepted does not depend on the machine);
* the environment variable ``QCDOS_MAX_MEMORY`` overrides it for a whole
  process (bytes, or a number with a binary suffix ``K``, ``M``, ``G``, ``T``:
  ``QCDOS_MAX_MEMORY=16G``; ``unlimited`` turns the check off);
* a ``max_memory=`` argument (bytes, or None for the environment/default)
  overrides both for one call, where a function takes it
  (:func:`qcdos.simulate`, :func:`qcdos.simulate_many`, :func:`qcdos.periodic`,
  :func:`qcdos.random_schedule`, :meth:`qcdos.DosSchedule.jammed`); the TOML
  loader and the ``qcdos`` command line use the environment variable.

The estimates count the arrays a call returns or keeps (plus the scratch
arrays of the same size it is known to build); they are lower bounds of the
peak, not exact figures.
"""

from __future__ import annotations

import math
import numbers
import os
import re

from .errors import ConfigError

__all__ = ["DEFAULT_MAX_MEMORY", "ENV_VAR", "max_memory", "check_memory", "format_bytes", "trace_bytes"]

#: Default limit in bytes (4 GiB) when neither ``max_memory=`` nor ``QCDOS_MAX_MEMORY`` is given.
DEFAULT_MAX_MEMORY = 4 * 2**30
#: Name of the environment variable that overrides :data:`DEFAULT_MAX_MEMORY`.
ENV_VAR = "QCDOS_MAX_MEMORY"

_SUFFIX = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}
_SIZE_TEXT = re.compile(r"^\s*(\d+(?:\.\d*)?)\s*([KMGT]?)(?:I?B)?\s*$", re.IGNORECASE)


#: Bytes per instant of a DoS mask while it is built (the bool mask plus an
#: int64 difference array and its cumulative sum; measured with tracemalloc,
#: rounded up), for estimates made before a mask is allocated.
MASK_BYTES_PER_INSTANT = 24


def _parse_size(text: str) -> float:
    """Bytes of ``"4294967296"``, ``"16G"``, ``"512MiB"``; ``math.inf`` for ``"unlimited"``."""
    if text.strip().lower() in ("unlimited", "inf", "none"):
        return math.inf
    match = _SIZE_TEXT.match(text)
    if not match:
        raise ConfigError(ENV_VAR, f"expected a number of bytes with an optional K/M/G/T suffix "
                                   f"(e.g. 16G) or 'unlimited', got {text!r}")
    value = float(match.group(1)) * _SUFFIX[match.group(2).upper()]
    if not value > 0:
        raise ConfigError(ENV_VAR, f"expected a size > 0, got {text!r}")
    return value


def max_memory(override=None) -> float:
    """The limit in bytes: ``override`` if given, else ``QCDOS_MAX_MEMORY``, else the default.

    Parameters
    ----------
    override : int, float or None
        Bytes (> 0; ``math.inf`` for no limit); None reads the environment.

    Returns
    -------
    float
        The limit (``math.inf`` when turned off).

    Raises
    ------
    ConfigError
        ``"max_memory"`` for a non-positive or non-numeric override,
        ``"QCDOS_MAX_MEMORY"`` for an unreadable environment value.
    """
    if override is not None:
        if isinstance(override, bool) or not isinstance(override, numbers.Real) or not float(override) > 0:
            raise ConfigError("max_memory", f"expected a number of bytes > 0 (or None), got {override!r}")
        return float(override)
    text = os.environ.get(ENV_VAR)
    return DEFAULT_MAX_MEMORY if text is None or not text.strip() else _parse_size(text)


def format_bytes(nbytes: float) -> str:
    """``1.5 GiB``-style text of a byte count (for error messages)."""
    if math.isinf(nbytes):
        return "unlimited"
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{int(nbytes)} B"


def check_memory(nbytes: float, field: str, what: str, limit=None) -> None:
    """Raise :class:`ConfigError` (``field``) when ``nbytes`` exceeds the memory limit.

    Parameters
    ----------
    nbytes : int or float
        Estimated bytes of the request (Python ints of any size are fine).
    field : str
        The argument or TOML key to name in the error.
    what : str
        What would be allocated, for the message (e.g. ``"the trace of 10^6 agents"``).
    limit : int, float or None
        ``max_memory`` override (see :func:`max_memory`).
    """
    cap = max_memory(limit)
    if nbytes > cap:
        raise ConfigError(field, f"{what} needs about {format_bytes(nbytes)}, above the memory limit of "
                                 f"{format_bytes(cap)} (raise it with max_memory=... or the environment "
                                 f"variable {ENV_VAR}, e.g. {ENV_VAR}=64G)")


def trace_bytes(agents: int, n: int, w: int, steps: int, itemsize: int, recorded) -> int:
    """Bytes of a :class:`~qcdos.trace.Trace` with ``steps + 1`` rows.

    Per instant and agent: ``x`` and the recorded ones of ``xhat``/``xtilde``
    (``n`` floats each), ``u`` (``w`` floats), ``z`` (``n`` int32), the
    overflow flag; per instant: theta (8), jammed and resolution flags (2),
    three int64 counters (24). The mask handed to the simulator and the
    resolution check's scratch copy of ``x`` are counted too.

    Parameters
    ----------
    agents, n, w, steps : int
        Network size, state and input sizes, instants after k = 0.
    itemsize : int
        Bytes of the working float (8 or 4).
    recorded : collection of str
        The optional fields kept (``"xhat", "xtilde", "u", "z"``).
    """
    per_agent = 2 * n * itemsize + 1  # x and its scratch copy, overflow
    per_agent += n * itemsize * (("xhat" in recorded) + ("xtilde" in recorded))
    per_agent += w * itemsize * ("u" in recorded) + 4 * n * ("z" in recorded)
    per_instant = 8 + 2 + 24 + 1  # theta, jammed/resolution flags, counters, the input mask
    return (int(steps) + 1) * (int(agents) * per_agent + per_instant)
