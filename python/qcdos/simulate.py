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
passes a schedule's intervals (the binding derives the mask with the rule of
``DosSchedule.jammed``, in C++) or a mask (the binding derives its intervals,
those of ``DosSchedule.from_steps``); the C++ side checks that its events
reproduce the mask at every instant and refuses to run otherwise
(``ConfigError("dos", ...)``), so ``trace.jammed`` is always exactly the
schedule's mask.
"""

from __future__ import annotations

import numbers
import functools
import weakref

import numpy as np

# available_cpus is re-exported: qcdos.simulate.available_cpus() is how users ask for the default thread count.
from ._util import STORAGES, WIRES, available_cpus, check_choice, check_steps, check_threads  # noqa: F401
from ._util import THREADS_IRRELEVANT_AGENTS, THREADS_IRRELEVANT_CELLS, dos_mask_and_intervals, environment_has
from .errors import ConfigError
from .limits import DEFAULT_MAX_MEMORY, ENV_VAR, check_memory, trace_bytes
from .limits import max_memory as memory_limit
from .loss import EMPTY_DROPS, IidLoss, realise
from .scenario import Scenario
from .trace import OPTIONAL_FIELDS, Trace, float_dtype, no_link_counts, record_fields, trace_from_attributes

__all__ = ["simulate", "BACKENDS", "MODES", "PACKET_PROFILES", "core_supports_drops"]

BACKENDS = ("cpp", "reference")
#: "unquantized": the same controller and DoS with exact communication (no quantizer, no theta),
#: cpp/src/unquantized_mode.cpp and qcdos.reference_unquantized; the baseline of qcdos.adversary.
MODES = ("faithful", "shared", "unquantized")
#: Packet profiles (docs/recovery.md): the verification window and the wire format of faithful mode.
PACKET_PROFILES = ("full", "compact")
#: Largest network configuration id of each profile.
_CONFIG_ID_MAX = {"full": 65535, "compact": 15}


@functools.lru_cache(maxsize=None)
def core_supports_drops() -> bool:
    """Whether the compiled simulator takes a loss realisation (``_core.simulate_network(drops=...)``).

    Builds of ``qcdos._core`` from before the loss-recovery protocol had only
    ``link_loss``/``seed`` with their own generator; ``qcdos.simulate`` then
    refuses lost packets on the C++ backend rather than mixing the two. The
    answer is computed once per process (the module cannot change under it).
    """
    import re

    from . import _core

    doc = getattr(_core.simulate_network, "__doc__", "") or ""
    return re.search(r"\bdrops\s*[:=]", doc.split("\n\n")[0]) is not None


def simulate(scenario: Scenario, dos, steps: int, backend: str = "cpp", mode: str = "faithful",
             link_loss: float = 0.0, seed: int = 0, dtype=np.float64, *, loss=None,
             packet_profile: str = "full", config_id: int = 0, wire: str = "indices",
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
    mode : {"faithful", "shared", "unquantized"}
        ``"faithful"`` (C++): every agent is a firmware ``Agent`` with its
        own decoder copies, fed real packets; every copy is checked bitwise
        against the sender's encoder after each instant. ``"shared"`` (C++):
        one decoded state per sender (valid under global DoS only); faster, and
        bit-identical to faithful mode. ``"unquantized"`` (both backends): the
        baseline with exact communication, decoders receive x^_j itself at
        non-jammed instants and predict with A at jammed ones; no quantizer,
        no theta (``z`` = 0, ``theta`` NaN). With ``backend="reference"`` it
        runs :func:`qcdos.reference_unquantized.simulate_unquantized_reference`.
    link_loss : float in [0, 1]
        Out-of-model per-link loss: each directed link drops its packet of
        each instant with this probability, i.e. ``loss=IidLoss(link_loss)``
        realised with ``seed`` (:class:`qcdos.loss.IidLoss`). Faithful mode
        and the reference model.
    seed : int
        Seed of the loss realisation (``numpy.random.default_rng(seed)``).
    loss : LossModel or array_like of shape (M, 3), keyword-only
        Lost packets beyond the DoS: a model of :mod:`qcdos.loss` (realised
        once with ``seed``) or a drops array of rows ``(k, sender,
        receiver)``. The same realisation goes to whichever backend runs, so
        the C++ simulator and the reference model see the same lost packets.
        Not together with ``link_loss > 0``. The agents run the loss-recovery
        protocol of docs/recovery.md; ``Trace`` reports losses, stale links,
        refreshes, recoveries and adoptions per instant and per link.
    packet_profile : {"full", "compact"}, keyword-only
        The packet format (docs/recovery.md): it sets the verification window
        (256 or 16 instants) and, with ``wire="bytes"``, the bytes sent.
    config_id : int, keyword-only
        The network configuration id written into every packet (0..65535
        full, 0..15 compact). It does not change the trace.
    dtype : {numpy.float64, numpy.float32}
        Working precision. The C++ backend runs float32 with run-time-size
        (Eigen::Dynamic) kernels only.
    threads : int or None, keyword-only
        C++: threads for the agents' loops, at most 1024 (``None``: every
        CPU the process may run on, ``available_cpus()``), each a contiguous
        range of at least 512 agents;
        the trace is the same bit for bit for any count. Shared mode uses more
        than one with the fixed-size double kernels only. ``meta["threads"]`` says how many ran.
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
        ``backend``, ``mode``, ``link_loss``, ``seed``, ``loss``,
        ``packet_profile``, ``config_id``, ``dtype``, ``wire``, ``storage``,
        ``record`` (``link_loss``/``loss`` also in shared mode, which has one
        decoder copy per sender and so only the paper's global DoS); ``steps`` also when the trace would exceed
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
    # Every check has a fast path for the values most calls pass (a plain int,
    # one of the allowed strings); anything else takes the full check, which
    # raises. A short run of a small network costs about as much as these
    # checks, see docs/performance.md.
    if not (type(steps) is int and 0 <= steps < _STEPS_LIMIT):
        steps = check_steps(steps)
    if not (type(backend) is str and backend in BACKENDS):
        backend = check_choice("backend", backend, BACKENDS)
    if not (type(mode) is str and mode in MODES):
        mode = check_choice("mode", mode, MODES)
    if not (type(wire) is str and wire in WIRES):
        wire = check_choice("wire", wire, WIRES)
    if not (type(storage) is str and storage in STORAGES):
        storage = check_choice("storage", storage, STORAGES)
    if not (type(link_loss) in (float, int) and 0.0 <= link_loss <= 1.0):
        if isinstance(link_loss, bool) or not isinstance(link_loss, numbers.Real) \
                or not 0.0 <= float(link_loss) <= 1.0:
            raise ConfigError("link_loss", f"expected a probability in [0, 1], got {link_loss!r}")
    link_loss = float(link_loss)
    if not (type(seed) is int and 0 <= seed < 2**64):
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed < 2**64:
            raise ConfigError("seed", f"expected an integer in [0, 2^64), got {seed!r}")
    if dtype is np.float64:  # the default, without a dtype lookup
        dt_, dtype_name = _FLOAT64, "float64"
    else:
        dt_ = float_dtype(dtype)
        dtype_name = _DTYPE_NAMES[dt_]
    prepared = _prepared(scenario)
    if dtype_name not in prepared["precision_ok"]:
        check_precision_once(scenario, dt_, dtype_name)
    N, n, w = prepared["sizes"]
    if threads is None and N < THREADS_IRRELEVANT_AGENTS and (steps + 1) * N < THREADS_IRRELEVANT_CELLS:
        # Every CPU (available_cpus()) or one: the same run, bit for bit and
        # in its threads (a network this small runs on one thread whatever is
        # asked, see _util), without asking the OS for the affinity mask.
        threads = 1
    elif not (type(threads) is int and 1 <= threads <= 1024):
        threads = check_threads(threads)
    if not (type(record) is str and record == "all"):
        record = record_fields(record)
    else:
        record = OPTIONAL_FIELDS
    # Before the DoS mask and the trace are allocated: a typo in steps or N must
    # be a clear error here, not a MemoryError (or an OOM kill) minutes later.
    nbytes = prepared["trace_bytes"].get((steps, dtype_name, record))
    if nbytes is None:
        nbytes = _remember_trace_bytes(prepared, steps, dt_, dtype_name, record)
    # The limit is read at every call (QCDOS_MAX_MEMORY may change between
    # calls); environment_has is the cheap test of the usual case, unset.
    limit = DEFAULT_MAX_MEMORY if max_memory is None and not environment_has(ENV_VAR) else memory_limit(max_memory)
    if nbytes > limit:  # the message only when it is needed
        check_memory(nbytes, "steps", f"the trace of {N} agents over {steps} instants", max_memory)
    if not (type(packet_profile) is str and packet_profile in PACKET_PROFILES):
        packet_profile = check_choice("packet_profile", packet_profile, PACKET_PROFILES)
    config_max = _CONFIG_ID_MAX[packet_profile]
    if not (type(config_id) is int and 0 <= config_id <= config_max):
        if isinstance(config_id, bool) or not isinstance(config_id, numbers.Integral) \
                or not 0 <= config_id <= config_max:
            raise ConfigError("config_id", f"expected an integer in 0..{config_max} for the "
                                           f"{packet_profile} profile, got {config_id!r}")
    if loss is not None and link_loss > 0:
        raise ConfigError("loss", "give either link_loss (i.i.d. loss) or a loss model/drops array, not both")
    lossy_arg = "loss" if loss is not None else ("link_loss" if link_loss > 0 else None)
    if lossy_arg is not None and backend == "cpp" and mode == "shared":
        raise ConfigError(lossy_arg, "shared mode keeps one decoder copy per sender, valid only under "
                                     "global DoS; lost packets need mode='faithful' or backend='reference'")
    if backend == "cpp" and (dos is None or _is_schedule(dos)):
        # The compiled simulator turns a schedule's intervals into the instant
        # mask itself (DosSchedule.jammed's rule, in C++): no mask in NumPy.
        mask, intervals = None, (_NO_INTERVALS if dos is None else dos.intervals)
    else:
        mask, intervals = dos_mask_and_intervals(dos, steps, scenario.delta_t)
    # The loss is realised once, here: both backends get the same array.
    if lossy_arg is None:
        drops = EMPTY_DROPS  # realise(None, ...)
    else:
        model = IidLoss(link_loss) if link_loss > 0 else loss
        drops = realise(model, scenario, steps, int(seed), name=lossy_arg)

    if mode == "unquantized" and (lossy_arg is not None or wire == "bytes"):
        raise ConfigError(lossy_arg or "wire",
                          "mode='unquantized' has the paper's global DoS and exact values only")
    if backend == "reference" and mode == "unquantized":
        from .reference_unquantized import simulate_unquantized_reference

        return simulate_unquantized_reference(scenario, mask, steps, dtype=dt_.type, record=record)
    if backend == "reference":
        trace = _reference(scenario, mask, steps, dt_, record, drops, packet_profile)
    else:
        if mode == "shared" and wire == "bytes":
            raise ConfigError("wire", "serialised packets exist only in mode='faithful'")
        network = prepared["network"]
        if network is None:
            network = _network(prepared)
        if network is not None and (drops is EMPTY_DROPS or drops.shape[0] == 0):
            # The common call: the scenario's arrays converted once (its
            # PreparedNetwork), positional arguments, and the Trace's
            # attributes, complete, and meta (with dtype, wire, the resolution
            # keys Trace would add and packet_profile, in the order they are
            # added below) built in C++: the Trace takes them as they are.
            return trace_from_attributes(network.trace_attributes(
                steps, mask, intervals, scenario.delta_t, mode, drops, packet_profile, config_id, wire, dtype_name,
                storage == "dynamic", threads, record))
        trace = _cpp(scenario, mask, intervals, steps, mode, drops, packet_profile, int(config_id), dt_, wire,
                     storage, threads, record, lossy_arg, dtype_name)
    trace.meta.setdefault("packet_profile", packet_profile)
    return trace  # meta['resolution_lost_from'/'..._for_good_from'] set by Trace


def _remember_trace_bytes(prepared: dict, steps: int, dt_: np.dtype, dtype_name: str, record: tuple) -> int:
    """limits.trace_bytes of this scenario's trace, kept per (steps, dtype,
    record) in its prepared dict (a loop of short runs computes it once; at
    most 256 entries)."""
    N, n, w = prepared["sizes"]
    nbytes = trace_bytes(N, n, w, steps, dt_.itemsize, record)
    known = prepared["trace_bytes"]
    if len(known) >= 256:
        known.clear()
    known[(steps, dtype_name, record)] = nbytes
    return nbytes


#: steps must be below this (check_steps: the packet's 32-bit instant counter).
_STEPS_LIMIT = 2**32 - 1
#: The names the compiled simulator takes for the working types (numpy's
#: dtype.name is computed in Python on every access).
_DTYPE_NAMES = {np.dtype(np.float64): "float64", np.dtype(np.float32): "float32"}
_FLOAT64 = np.dtype(np.float64)
#: No DoS: no intervals (the compiled simulator then builds the all-False mask).
_NO_INTERVALS = np.zeros((0, 2))
_NO_INTERVALS.flags.writeable = False


def _is_schedule(dos) -> bool:
    """A :class:`~qcdos.dos.DosSchedule` itself (not a subclass or look-alike,
    whose ``jammed`` may follow other rules than the one the C++ side mirrors)."""
    from .dos_schedule import DosSchedule

    return type(dos) is DosSchedule


def _reference(scenario, mask, steps, dt_, record, drops, packet_profile) -> Trace:
    from .reference import simulate_reference

    return simulate_reference(scenario, mask, steps, dtype=dt_.type, record=record, drops=drops,
                              packet_profile=packet_profile)


# Per scenario (immutable, compared by identity): the precision checks already
# passed, the contiguous float64 arrays the compiled simulator takes and their
# _core.PreparedNetwork, so that a loop of short runs of one scenario pays for
# none of them again (simulate's fixed cost at N = 4 and one instant, see
# docs/performance.md). The last scenario is looked up first: a weak reference
# compared by identity, cheaper than a WeakKeyDictionary lookup.
_PREPARED: "weakref.WeakKeyDictionary[Scenario, dict]" = weakref.WeakKeyDictionary()
_NO_LAST: tuple = (lambda: None, None)
_LAST_PREPARED: tuple = _NO_LAST


def _prepared(scenario: Scenario) -> dict:
    ref, got = _LAST_PREPARED
    if ref() is scenario:
        return got
    got = _PREPARED.get(scenario)
    if got is None:
        indptr, indices, weights = scenario.adjacency_lists()
        as64 = lambda m: None if m is None else np.ascontiguousarray(m, dtype=np.float64)  # noqa: E731
        got = {"precision_ok": set(), "network": None, "sizes": (scenario.N, scenario.n, scenario.w),
               "trace_bytes": {}}
        got["arrays"] = dict(
            A=as64(scenario.A), B=as64(scenario.B), C=as64(scenario.C), F=as64(scenario.F), K=as64(scenario.K),
            gamma1=scenario.gamma1, gamma2=scenario.gamma2, theta0=scenario.theta0, sigma=scenario.sigma,
            R=scenario.R, indptr=indptr, indices=indices, weights=weights, x0=as64(scenario.x0))
        _PREPARED[scenario] = got
    _set_last(scenario, got)
    return got


def _set_last(scenario: Scenario, got: dict) -> None:
    global _LAST_PREPARED
    _LAST_PREPARED = (weakref.ref(scenario, _forget_last), got)


def _forget_last(ref) -> None:
    """The last scenario was collected: let its arrays go with it."""
    global _LAST_PREPARED
    if _LAST_PREPARED[0] is ref:
        _LAST_PREPARED = _NO_LAST


def _network(prepared: dict):
    """The scenario's ``_core.PreparedNetwork`` (made on first use), or None
    for a build of ``_core`` without it."""
    network = prepared["network"]
    if network is None:
        from . import _core

        if not hasattr(_core, "PreparedNetwork"):
            return None
        network = _core.PreparedNetwork(**prepared["arrays"])
        if hasattr(network, "set_zero_link_counts"):
            network.set_zero_link_counts(no_link_counts(prepared["sizes"][0]))
        else:  # a build from before trace_attributes
            return None
        prepared["network"] = network
    return network


def check_precision_once(scenario: Scenario, dt_: np.dtype, dtype_name: str | None = None) -> None:
    """``scenario.check_precision(dt_)``, once per scenario object and float type
    (for :mod:`qcdos.batch` too; not part of the public API)."""
    dtype_name = dtype_name or _DTYPE_NAMES[dt_]
    ok = _prepared(scenario)["precision_ok"]
    if dtype_name not in ok:
        scenario.check_precision(dt_)
        ok.add(dtype_name)


def scenario_arrays(scenario: Scenario) -> dict:
    """The scenario as the compiled simulator takes it (contiguous float64 arrays,
    CSR lists, the zoom and quantizer parameters), converted once per scenario
    object: the keys of ``_core.simulate_network``'s scenario arguments (for
    :mod:`qcdos.batch` too; not part of the public API). Do not modify."""
    return _prepared(scenario)["arrays"]


def _cpp(scenario, mask, intervals, steps, mode, drops, packet_profile, config_id, dt_, wire, storage, threads=1,
         record=OPTIONAL_FIELDS, lossy_arg=None, dtype_name=None) -> Trace:
    """The compiled simulator; ``mask`` or ``intervals`` may be None (the C++
    side derives the one from the other and checks that they agree)."""
    from . import _core

    loss_kwargs = {}
    if core_supports_drops():
        loss_kwargs = dict(drops=drops if drops.shape[0] == 0 else np.ascontiguousarray(drops, dtype=np.int64),
                           packet_profile=packet_profile, config_id=config_id)
    elif drops.shape[0] or packet_profile != "full":
        # An old build: its link_loss has another generator and another protocol.
        raise ConfigError(lossy_arg or "packet_profile",
                          "this build of qcdos._core predates the loss-recovery protocol (no drops= argument); "
                          "use backend='reference' or rebuild")
    dtype_name = dtype_name or _DTYPE_NAMES[dt_]
    out = _core.simulate_network(
        **_prepared(scenario)["arrays"], steps=steps, jammed=mask, intervals=intervals, delta_t=scenario.delta_t,
        mode=mode, wire_bytes=(wire == "bytes"), dtype=dtype_name, force_dynamic=(storage == "dynamic"),
        threads=threads, record=record, **loss_kwargs)
    meta = out.pop("meta")  # a fresh dict per call
    # Trace.resolution_lost came from the moments of x the simulator computed,
    # in C++ (qcdos.trace.resolution_lost's formula, the same bits).
    del out["x_moments"]
    meta["dtype"] = dtype_name
    meta["wire"] = wire
    return Trace(**out, delta_t=scenario.delta_t, backend="cpp", mode=mode, meta=meta)
