"""Network simulation: the compiled discrete-event simulator or the NumPy oracle.

:func:`simulate` is the one entry point. ``backend="cpp"`` runs the C++
simulator of ``cpp/src`` (the firmware's own ``Agent``/``LinearPlant``
classes, see ``docs/simulator.md``); ``backend="reference"`` runs
:func:`qcdos.reference.simulate_reference`, an independent NumPy model of the
paper's equations. Both return a :class:`~qcdos.trace.Trace`.

Event model (C++ backend). Sampling instants are ``k * delta_t``; DoS on/off
transitions happen at the schedule's interval ends, at arbitrary times. The
simulator turns every interval into an "on" and an "off" event at the first
instant they affect, using the same rule as
:meth:`qcdos.dos.DosSchedule.jammed` (comparison in units of Delta with a
``1e-9`` tolerance), and sweeps events and instants in time order. Python
passes both the intervals and the mask ``DosSchedule.jammed(steps, delta_t)``;
the C++ side checks that its events reproduce the mask at every instant and
refuses to run otherwise (``ConfigError("dos", ...)``), so ``trace.jammed`` is
always exactly the schedule's mask.
"""

from __future__ import annotations

import numbers

import numpy as np

# available_cpus is re-exported: qcdos.simulate.available_cpus() is how users ask for the default thread count.
from ._util import STORAGES, WIRES, available_cpus, check_choice, check_steps, check_threads  # noqa: F401
from ._util import dos_mask_and_intervals
from .errors import ConfigError
from .limits import check_memory, trace_bytes
from .scenario import Scenario
from .trace import OPTIONAL_FIELDS, Trace, float_dtype, record_fields, resolution_lost

__all__ = ["simulate", "BACKENDS", "MODES"]

BACKENDS = ("cpp", "reference")
MODES = ("faithful", "shared")
def simulate(scenario: Scenario, dos, steps: int, backend: str = "cpp", mode: str = "faithful",
             link_loss: float = 0.0, seed: int = 0, dtype=np.float64, *, wire: str = "indices",
             storage: str = "auto", threads: int | None = None, record="all", max_memory=None) -> Trace:
    """Simulate a network of agents running the paper's scheme.

    Parameters
    ----------
    scenario : Scenario
        Dynamics, gains, graph (dense or sparse Laplacian), quantizer, zoom.
    dos : DosSchedule, array_like of bool, or None
        The attacker. A schedule is evaluated at the instants with
        ``dos.jammed(steps, scenario.delta_t)``; a boolean mask must have
        length ``steps + 1`` with ``mask[0]`` False; ``None`` means no DoS.
    steps : int
        Number of instants after k = 0.
    backend : {"cpp", "reference"}
        Compiled simulator or the NumPy oracle.
    mode : {"faithful", "shared"}
        C++ only. ``"faithful"``: every agent is a firmware ``Agent`` with its
        own decoder copies, fed real packets; every copy is checked bitwise
        against the sender's encoder after each instant. ``"shared"``: one
        decoded state per sender (valid under global DoS only); faster, and
        bit-identical to faithful mode.
    link_loss : float in [0, 1]
        Out-of-model per-link loss: at every non-jammed instant each directed
        link drops its packet with this probability. Faithful C++ mode only.
    seed : int
        Seed of the per-link loss generator (``std::mt19937_64``).
    dtype : {numpy.float64, numpy.float32}
        Working precision. The C++ backend runs float32 with run-time-size
        (Eigen::Dynamic) kernels only.
    threads : int or None, keyword-only
        C++: threads for the agents' loops, at most 1024 (``None``: every
        CPU the process may run on, ``available_cpus()``), each a contiguous
        range of at least 512 agents;
        the trace is the same bit for bit for any count. Shared mode uses more
        than one with the fixed-size double kernels only, faithful mode not
        with ``link_loss`` (its random draws are taken in link order).
        ``meta["threads"]`` says how many ran.
    wire : {"indices", "bytes"}, keyword-only
        Faithful mode: hand each receiver the packet header and indices
        (``Agent.receive``), or serialise and parse real packet bytes with CRC
        (``Agent.receive_packet``). The results are the same.
    storage : {"auto", "dynamic"}, keyword-only
        ``"auto"`` picks a fixed-size kernel for (n, w, v) in {(1,1,1),
        (2,2,1), (2,1,1)} (double); ``"dynamic"`` forces run-time sizes.
    record : "all" or collection of str, keyword-only
        Which optional per-agent arrays to keep for every instant: names among
        ``"xhat", "xtilde", "u", "z"`` (default ``"all"``). The others are None
        in the trace and cost no memory (two rows of scratch); ``x``,
        ``overflow`` and the per-instant arrays are always recorded, so
        ``record=("x",)`` keeps the plant states only (a full trace of N = 10^4
        agents, n = 2 and 10^3 instants is 730 MB, the states alone 160 MB).
        Both backends; the recorded arrays are the same bits either way.
    max_memory : int, float or None, keyword-only
        Bytes the trace may take (:func:`qcdos.limits.trace_bytes`); None: the
        environment variable ``QCDOS_MAX_MEMORY`` or the default of 4 GiB
        (:mod:`qcdos.limits`). Larger runs are refused before anything is
        allocated.

    Returns
    -------
    Trace
        All arrays of :class:`~qcdos.trace.Trace` plus ``copy_mismatches``.
        ``theta`` is agent 0's scale (all agents agree unless per-link loss
        desynchronised them; ``meta["theta_mismatches"]`` counts agent-instants
        that differed). ``meta["resolution_lost_from"]`` is the first instant
        at which the float type no longer resolves delta = x - mean(x)
        (:func:`qcdos.trace.resolution_lost`; it happens with rho(A) > 1 as
        the common mode grows like rho(A)^k), or None. It is reported in the
        trace rather than as a warning so that long runs stay quiet; check it
        before reading disagreement values. The flag can flicker for a few
        instants while delta crosses the threshold; ``meta["resolution_lost_for_good_from"]``
        is the instant from which it stays on to the end (None if it is off
        at the last instant). Other ``meta`` keys (C++):
        ``kernel`` (instantiation used), ``simd`` (shared mode: ``"avx2"`` or
        ``"sse2"`` copy of the fixed-size loops, chosen at run time;
        ``QCDOS_SIMD=baseline`` in the environment forces ``"sse2"``;
        ``"scalar"`` otherwise), ``threads``, ``dos_events``, ``zoom_guard``
        (first instant theta was clamped, or None), ``rejected_packets``,
        ``wire_id_colours``, ``short_addresses``, ``bytes_per_agent``.

    Raises
    ------
    ConfigError
        Naming the offending argument: ``scenario``, ``dos``, ``steps``,
        ``backend``, ``mode``, ``link_loss``, ``seed``, ``dtype``, ``wire``,
        ``storage``, ``record``; ``steps`` also when the trace would exceed
        the memory limit (the message gives the estimate and the limit).

    Notes
    -----
    Packets carry 16-bit sender ids. For N <= 65536 an agent's id is its index;
    beyond, faithful mode assigns ids by a greedy distance-2 colouring (an agent
    must only tell its neighbours apart), and refuses graphs that would need
    more than 65536 ids (e.g. a huge star): use ``mode="shared"`` there.
    """
    if not isinstance(scenario, Scenario):
        raise ConfigError("scenario", f"expected a Scenario, got {type(scenario).__name__}")
    steps = check_steps(steps)
    backend = check_choice("backend", backend, BACKENDS)
    mode = check_choice("mode", mode, MODES)
    wire = check_choice("wire", wire, WIRES)
    storage = check_choice("storage", storage, STORAGES)
    if isinstance(link_loss, bool) or not isinstance(link_loss, numbers.Real) or not 0.0 <= float(link_loss) <= 1.0:
        raise ConfigError("link_loss", f"expected a probability in [0, 1], got {link_loss!r}")
    link_loss = float(link_loss)
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed < 2**64:
        raise ConfigError("seed", f"expected an integer in [0, 2^64), got {seed!r}")
    dt_ = float_dtype(dtype)
    scenario.check_precision(dt_)
    threads = check_threads(threads)
    record = record_fields(record)
    # Before the DoS mask and the trace are allocated: a typo in steps or N must
    # be a clear error here, not a MemoryError (or an OOM kill) minutes later.
    check_memory(trace_bytes(scenario.N, scenario.n, scenario.w, steps, dt_.itemsize, record), "steps",
                 f"the trace of {scenario.N} agents over {steps} instants", max_memory)
    mask, intervals = dos_mask_and_intervals(dos, steps, scenario.delta_t)

    if backend == "reference":
        if link_loss > 0:
            raise ConfigError("link_loss", "the reference model has only the paper's global DoS; use backend='cpp'")
        trace = _reference(scenario, mask, steps, dt_, record)
    else:
        if mode == "shared" and link_loss > 0:
            raise ConfigError("link_loss", "shared mode keeps one decoder copy per sender, valid only under "
                                           "global DoS; per-link loss needs mode='faithful'")
        if mode == "shared" and wire == "bytes":
            raise ConfigError("wire", "serialised packets exist only in mode='faithful'")
        trace = _cpp(scenario, mask, intervals, steps, mode, link_loss, int(seed), dt_, wire, storage, threads, record)
    return trace  # meta['resolution_lost_from'/'..._for_good_from'] set by Trace


def _reference(scenario, mask, steps, dt_, record) -> Trace:
    from .reference import simulate_reference

    return simulate_reference(scenario, mask, steps, dtype=dt_.type, record=record)


def _iid_drops(indptr, indices, steps, mask, link_loss, seed):
    """TRANSITION (firmware branch, replaced by qcdos.loss on the reference branch): i.i.d. per-link loss
    with probability link_loss as the (k, sender, receiver) drop list the C++ simulator takes, one uniform
    draw per link and non-jammed instant in (k, receiver, sender) order."""
    if link_loss <= 0:
        return np.zeros((0, 3), dtype=np.int64)
    rng = np.random.default_rng(seed)
    receivers = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
    rows = []
    for k in range(1, steps + 1):
        if mask[k]:
            continue
        lost = rng.random(len(indices)) < link_loss
        rows.append(np.stack([np.full(int(lost.sum()), k), indices[lost], receivers[lost]], axis=1))
    return np.concatenate(rows).astype(np.int64) if rows else np.zeros((0, 3), dtype=np.int64)


def _cpp(scenario, mask, intervals, steps, mode, link_loss, seed, dt_, wire, storage, threads=1,
         record=OPTIONAL_FIELDS) -> Trace:
    from . import _core

    indptr, indices, weights = scenario.adjacency_lists()
    F = None if scenario.F is None else np.ascontiguousarray(scenario.F, dtype=np.float64)
    out = _core.simulate_network(
        np.ascontiguousarray(scenario.A), np.ascontiguousarray(scenario.B), np.ascontiguousarray(scenario.C), F,
        np.ascontiguousarray(scenario.K), scenario.gamma1, scenario.gamma2, scenario.theta0, scenario.sigma,
        scenario.R, indptr, indices, weights, np.ascontiguousarray(scenario.x0), steps,
        np.ascontiguousarray(mask, dtype=bool), np.ascontiguousarray(intervals, dtype=np.float64),
        scenario.delta_t, mode=mode, drops=_iid_drops(indptr, indices, steps, mask, link_loss, seed),
        wire_bytes=(wire == "bytes"), dtype=dt_.name, force_dynamic=(storage == "dynamic"), threads=threads,
        record=record)
    # TRANSITION (firmware branch): Trace gains the recovery fields on the reference branch; until then
    # they are dropped here.
    import dataclasses
    known = {f.name for f in dataclasses.fields(Trace)}
    for key in [k for k in out if k not in known and k not in ("meta", "x_moments")]:
        out.pop(key)
    meta = dict(out.pop("meta"))
    out["resolution_lost"] = resolution_lost(out["x"], moments=out.pop("x_moments"))
    meta["dtype"] = dt_.name
    meta["wire"] = wire
    return Trace(**out, delta_t=scenario.delta_t, backend="cpp", mode=mode, meta=meta)
