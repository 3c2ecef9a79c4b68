"""Helpers shared by several modules of the package (private: not part of the API).

Every helper that more than one module needs lives here, so that no module
imports another module's ``_private`` names. At module level this module
depends on NumPy and :mod:`qcdos.errors` only, so any module may import it
cheaply (``check_scenario`` imports :mod:`qcdos.scenario` when called).

Contents
--------
``real_matrix``
    validated float64 2-D matrix (the Scenario's and the design calculator's converter)
``json_value`` / ``from_json_value``
    JSON-safe copies with non-finite floats as the strings ``"inf"``/``"-inf"``/``"nan"``
``format_number``
    a report number formatted with a format spec; the JSON strings pass through
``check_steps``, ``check_choice``, ``check_threads``, ``dos_mask_and_intervals``, ``WIRES``, ``STORAGES``
    argument checks shared by :func:`qcdos.simulate` and :func:`qcdos.simulate_many`
``environment_has``, ``THREADS_IRRELEVANT_AGENTS``, ``THREADS_IRRELEVANT_CELLS``
    the cheap tests of :func:`qcdos.simulate`'s fast path (an environment variable set; a run too small for threads)
``dos_real``, ``dos_int``, ``dos_delta_t``, ``dos_window``, ``dos_rng``, ``dos_steps_for``, ``GRID_TOL``
    argument checks of the DoS modules (:mod:`qcdos.dos_schedule`, :mod:`qcdos.dos_generators`)
``check_integer``, ``check_scenario``
    argument checks of the loss modules (:mod:`qcdos.loss`, :mod:`qcdos.loss_models`)
"""

from __future__ import annotations

import math
import numbers
import os

import numpy as np

from .errors import ConfigError

#: Values of the ``wire`` argument of the simulators.
WIRES = ("indices", "bytes")
#: Values of the ``storage`` argument of the simulators.
STORAGES = ("auto", "dynamic")


# --------------------------------------------------------------------------- matrices


def real_matrix(name: str, value, shape: tuple[int | None, int | None]) -> np.ndarray:
    """Float64 2-D copy of ``value``; scalars become 1x1, 1-D arrays columns.

    Parameters
    ----------
    name : str
        Field named in the error.
    value : array_like
        The matrix.
    shape : (int or None, int or None)
        Required rows and columns; None accepts any.

    Raises
    ------
    ConfigError
        If ``value`` is not a real 2-D array of that shape or holds NaN/Inf.
        Only real numbers are taken: bools, complex numbers (whose imaginary
        part a cast would drop), strings and None are refused rather than
        converted.
    """
    check_real_entries(name, value)
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ConfigError(name, f"expected a real matrix, got {type(value).__name__}") from exc
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        arr = arr.reshape(-1, 1)
    if arr.ndim != 2:
        raise ConfigError(name, f"expected a 2-D matrix, got an array with {arr.ndim} dimensions")
    rows, cols = shape
    want = f"({'any' if rows is None else rows}, {'any' if cols is None else cols})"
    if (rows is not None and arr.shape[0] != rows) or (cols is not None and arr.shape[1] != cols):
        raise ConfigError(name, f"expected shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(name, "contains NaN or Inf")
    return arr


def check_real_entries(name: str, value) -> None:
    """ConfigError unless ``value`` holds integers or floats only (no bool, complex, text, None)."""
    if value is None or isinstance(value, (str, bytes, bool, np.bool_)):
        raise ConfigError(name, f"expected a real matrix, got {value!r}")
    try:
        kind = np.asarray(value).dtype.kind
    except (TypeError, ValueError, OverflowError) as exc:  # ragged rows, ints beyond any dtype
        raise ConfigError(name, f"expected a real matrix, got {type(value).__name__}") from exc
    if kind not in "iuf":
        what = {"b": "booleans", "c": "complex numbers", "O": "objects (None, mixed or huge integers?)",
                "U": "strings", "S": "bytes"}.get(kind, f"dtype kind {kind!r}")
        raise ConfigError(name, f"expected a real matrix, got {what}")


# --------------------------------------------------------------------------- JSON


def json_value(v):
    """JSON-safe copy: NumPy scalars/arrays to Python, non-finite floats to "inf"/"-inf"/"nan"."""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (numbers.Integral,)):
        return int(v)
    if isinstance(v, numbers.Real):
        v = float(v)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    if isinstance(v, dict):
        return {str(k): json_value(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_value(x) for x in v]
    if isinstance(v, np.ndarray):
        return json_value(v.tolist())
    return v


def from_json_value(v):
    """Inverse of :func:`json_value` for one scalar: the strings "inf"/"-inf"/"nan" back to floats."""
    if v in ("inf", "-inf", "nan"):
        return float(v)
    return v


def format_number(v, spec: str = ".3g") -> str:
    """A report number formatted with ``spec``; the JSON-ready reports hold
    non-finite floats as the strings "nan"/"inf", which pass through."""
    return format(v, spec) if isinstance(v, float) else str(v)


# --------------------------------------------------------------------------- simulator arguments


def check_steps(steps) -> int:
    """The ``steps`` argument of the simulators: an integer in [0, 2^32 - 1)."""
    if isinstance(steps, bool) or not isinstance(steps, numbers.Integral) or steps < 0:
        raise ConfigError("steps", f"expected an integer >= 0, got {steps!r}")
    if steps >= 2**32 - 1:
        raise ConfigError("steps", "must be < 2^32 - 1 (the packet's instant counter is 32-bit)")
    return int(steps)


def check_choice(field: str, value, allowed) -> str:
    """``value`` if it is one of the strings ``allowed``, else ``ConfigError(field, ...)``."""
    if not isinstance(value, str) or value not in allowed:
        raise ConfigError(field, f"expected one of {', '.join(map(repr, allowed))}, got {value!r}")
    return value


def available_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one,
    e.g. under taskset or a container's cpuset), else ``os.cpu_count()``."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not on Linux
        return os.cpu_count() or 1


#: Below these sizes the compiled simulator runs on one thread whatever ``threads`` asks
#: (cpp/src: ``team_size`` gives each thread at least 512 agents of the instant loop, so
#: N < 1024 is one thread; ``state_moments`` takes one thread per 65536 agent-rows), so
#: ``threads=None`` there need not ask the OS for the affinity mask (:func:`available_cpus`):
#: 1 gives the same run and the same meta. (Only ``prefault``, which touches the trace's
#: pages before the run, may use fewer threads than every CPU: for a trace above 64 MiB,
#: which these sizes reach only with large n.)
THREADS_IRRELEVANT_AGENTS = 1024
THREADS_IRRELEVANT_CELLS = 65536


def environment_has(name: str) -> bool:
    """Whether ``os.environ`` holds ``name``, read now, as ``name in os.environ``.

    ``os.environ.get`` raises and catches two ``KeyError`` inside when the
    variable is unset, which is the usual case and costs about a tenth of a
    short ``simulate()`` call; CPython's ``os.environ`` keeps its items in
    the dict ``_data`` under encoded keys, which is read directly when it is
    there (the same answer: every change to ``os.environ`` goes through it).
    Other implementations, and an ``os.environ`` replaced by another mapping
    since import, take ``name in os.environ``.
    """
    data, key = _ENVIRON_DATA, _ENVIRON_KEYS.get(name)
    if data is None or key is None or os.environ is not _ENVIRON or os.environ._data is not data:
        return name in os.environ
    return key in data


def _environ_internals():
    data = getattr(os.environ, "_data", None)
    encode = getattr(os.environ, "encodekey", None)
    if type(data) is not dict or encode is None:
        return None, None
    return data, encode


_ENVIRON = os.environ
_ENVIRON_DATA, _encode_key = _environ_internals()
#: The encoded keys of the variables environment_has is asked about.
_ENVIRON_KEYS = {name: _encode_key(name) for name in ("QCDOS_MAX_MEMORY",)} if _encode_key else {}


def check_threads(threads) -> int:
    """The ``threads`` argument: None means every CPU the process may use."""
    if threads is None:
        return available_cpus()
    if isinstance(threads, bool) or not isinstance(threads, numbers.Integral) or not 1 <= threads <= 1024:
        raise ConfigError("threads", f"expected an integer in [1, 1024] or None, got {threads!r}")
    return int(threads)


def dos_mask_and_intervals(dos, steps: int, delta_t: float) -> tuple[np.ndarray, np.ndarray | None]:
    """Per-instant mask (length steps+1) and (Q, 2) intervals in seconds of a DoS argument.

    ``dos`` is a :class:`~qcdos.dos.DosSchedule` (duck-typed), a boolean mask of
    shape (steps+1,) or None (no DoS). For a mask the intervals are None: the
    C++ callers derive them from the mask (``_core.mask_intervals``, the
    intervals of ``DosSchedule.from_steps``), the reference model needs none.
    """
    if dos is None:
        return np.zeros(steps + 1, dtype=bool), np.zeros((0, 2))
    if hasattr(dos, "jammed") and hasattr(dos, "intervals") and not isinstance(dos, np.ndarray):
        mask = np.asarray(dos.jammed(steps, delta_t), dtype=bool)
        intervals = np.asarray(dos.intervals, dtype=np.float64).reshape(-1, 2)
        return mask, intervals
    arr = np.asarray(dos)
    if arr.dtype != np.bool_:
        raise ConfigError("dos", f"expected a DosSchedule, a boolean mask or None, got an array of dtype {arr.dtype}")
    if arr.ndim != 1 or arr.size != steps + 1:
        raise ConfigError("dos", f"a boolean mask must have shape (steps+1,) = ({steps + 1},), got {arr.shape}")
    if arr[0]:
        raise ConfigError("dos", "mask[0] must be False: there is no transmission attempt at instant 0")
    return arr.copy(), None


# --------------------------------------------------------------------------- DoS arguments (qcdos.dos_*)

#: Tolerance, in units of Delta, for comparing an instant k*Delta with an interval end.
GRID_TOL = 1e-9

# Memory estimates checked against qcdos.limits before allocating (measured
# peaks with tracemalloc, rounded up): a schedule keeps starts and lengths and
# builds a few same-sized temporaries (sorting, validity masks); jammed() builds
# the bool mask plus an int64 difference array and its cumulative sum
# (limits.MASK_BYTES_PER_INSTANT); the random generator also holds its Dirichlet draws.
DOS_BYTES_PER_INTERVAL = 80
DOS_GENERATOR_BYTES_PER_INTERVAL = 120


def dos_real(field: str, value, *, minimum: float | None = None, strict: bool = False,
          allow_inf: bool = False) -> float:
    """Validated float; ``minimum`` with ``strict`` means ``> minimum`` else ``>=``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(field, f"expected a real number, got {value!r}")
    v = float(value)
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ConfigError(field, f"must be finite, got {value!r}")
    if minimum is not None:
        if strict and not v > minimum:
            raise ConfigError(field, f"must be > {minimum:g}, got {value!r}")
        if not strict and not v >= minimum:
            raise ConfigError(field, f"must be >= {minimum:g}, got {value!r}")
    return v


def dos_int(field: str, value, *, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ConfigError(field, f"expected an integer, got {value!r}")
    v = int(value)
    if v < minimum:
        raise ConfigError(field, f"must be >= {minimum}, got {v}")
    return v


def dos_delta_t(value) -> float:
    return dos_real("delta_t", value, minimum=0.0, strict=True)


def dos_window(tau, t) -> tuple[float, float]:
    tau = dos_real("tau", tau)
    t = dos_real("t", t)
    if t < tau:
        raise ConfigError("t", f"window end t={t!r} is before its start tau={tau!r}")
    return tau, t


def dos_rng(rng) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (numbers.Integral, np.random.SeedSequence)) and not isinstance(rng, bool):
        if isinstance(rng, numbers.Integral) and int(rng) < 0:
            raise ConfigError("rng", f"seed must be >= 0, got {rng!r}")
        return np.random.default_rng(rng)
    raise ConfigError(
        "rng", f"pass an int seed or a numpy.random.Generator (reproducibility), got {rng!r}"
    )


def dos_steps_for(horizon: float, delta_t: float) -> int:
    """Number of instants k >= 1 with k*Delta <= horizon (same tolerance as jammed())."""
    ratio = horizon / delta_t
    if not math.isfinite(ratio):  # horizon = 1e300, delta_t = 1e-300: not an OverflowError
        raise ConfigError("horizon", f"{horizon!r} s holds more instants of {delta_t!r} s than can be counted")
    return int(math.floor(ratio + GRID_TOL))


# --------------------------------------------------------------------------- loss arguments (qcdos.loss*)


def check_integer(name: str, value, low: int | None = None) -> int:
    """``value`` as an int (no bool), at least ``low`` if given, else ``ConfigError(name, ...)``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ConfigError(name, f"expected an integer, got {value!r}")
    value = int(value)
    if low is not None and value < low:
        raise ConfigError(name, f"expected an integer >= {low}, got {value}")
    return value


def check_scenario(scenario):
    """``scenario`` if it is a :class:`~qcdos.scenario.Scenario`, else ``ConfigError("scenario", ...)``."""
    from .scenario import Scenario  # lazily: scenario.py imports this module

    if not isinstance(scenario, Scenario):
        raise ConfigError("scenario", f"expected a Scenario, got {type(scenario).__name__}")
    return scenario
