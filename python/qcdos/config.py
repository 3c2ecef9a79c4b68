"""TOML scenario files: everything :func:`qcdos.cli` needs to simulate one network.

Layout (every key is checked; unknown keys are errors, so typos are caught)::

    name = "paper_general"            # optional, default: the file's stem; a plain file name
                                      # (no '/', '\\', '..', control characters; <= 200 bytes)
    description = "..."               # optional

    [system]
    A = [[1.1162, 0.1109], [0.2218, 1.1162]]
    B = [[0.1052, 0.0053], [0.0, 0.1052]]
    C = [[1.0, 2.0]]
    F = [[0.2757], [0.2134]]          # optional; omit when the state is measured (C = I)
    delta_t = 0.1                     # optional, default 0.1 s

    [graph]                           # exactly one of laplacian / edges
    laplacian = [[3, -1, -1, -1], ...]
    # edges = [[0, 1], [1, 2, 0.5]]   # undirected, optional weight (default 1)
    # agents = 20                     # optional with edges (default: max index + 1)

    [gains]
    K = [[4.2, 0.0], [0.0, 4.2]]

    [quantizer]
    R = 5
    sigma = 0.5

    [zoom]
    theta0 = 0.8
    gamma1 = 0.85
    gamma2 = 1.4

    [initial]
    x0 = [[1.0, -0.6], ...]           # one row per agent
    C_x0 = 1.0                        # optional, default max |x0|

    [simulation]
    horizon = 10.0                    # seconds (or steps = 100); steps = round(horizon/delta_t)

    [dos]
    kind = "random"                   # "none" | "random" | "periodic" | "intervals" | "mask"
    # random:    n_intervals, jammed_time, seed, placement ("continuous"|"grid"),
    #            quantize_lengths, min_length, min_gap, concentration
    # periodic:  period, duty_cycle, phase
    # intervals: intervals = [[start, length], ...]
    # mask:      jammed = [0, 0, 1, ...] (length steps+1)  or  jammed_instants = [3, 4, 9]

Scalars may be written as plain numbers (``A = 1.1``); a flat list is a column
(``x0 = [1.0, -0.6, 0.3, -0.9]`` for scalar agents). Errors are
:class:`~qcdos.errors.ConfigError` with ``source`` = the file and ``field`` =
the dotted key, e.g. ``examples/x.toml: quantizer.R: expected an integer >= 1, got -3``.
A file that cannot be read, is not UTF-8 or not TOML is a ConfigError too
(fields ``file`` and ``toml``). ``simulation.steps`` (or ``horizon / delta_t``)
must be below 2^32 - 1 and its DoS mask within the memory limit
(:mod:`qcdos.limits`), so that neither ``qcdos run`` nor ``qcdos design``
starts allocating for a typo.
"""

from __future__ import annotations

import math
import numbers
import os
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from .dos import DosSchedule, periodic, random_schedule
from .limits import MASK_BYTES_PER_INSTANT
from .errors import ConfigError
from .examples import Example
from .limits import check_memory
from .scenario import Scenario

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python < 3.11
    import tomli as _toml  # type: ignore[no-redef]

__all__ = ["load_config", "parse_config", "read_toml", "SCHEMA"]

#: Allowed keys per table ("" = top level).
SCHEMA: dict[str, set[str]] = {
    "": {"name", "description", "system", "graph", "gains", "quantizer", "zoom", "initial",
         "simulation", "dos"},
    "system": {"A", "B", "C", "F", "delta_t"},
    "graph": {"laplacian", "edges", "agents"},
    "gains": {"K"},
    "quantizer": {"R", "sigma"},
    "zoom": {"theta0", "gamma1", "gamma2"},
    "initial": {"x0", "C_x0"},
    "simulation": {"horizon", "steps"},
    "dos": {"kind", "n_intervals", "jammed_time", "seed", "placement", "quantize_lengths",
            "min_length", "min_gap", "concentration", "period", "duty_cycle", "phase",
            "intervals", "jammed", "jammed_instants"},
}
_REQUIRED = {"system": {"A", "B", "C"}, "gains": {"K"}, "quantizer": {"R", "sigma"},
             "zoom": {"theta0", "gamma1", "gamma2"}, "initial": {"x0"}}
_DOS_KEYS = {
    "none": set(),
    "random": {"n_intervals", "jammed_time", "seed", "placement", "quantize_lengths", "min_length",
               "min_gap", "concentration"},
    "periodic": {"period", "duty_cycle", "phase"},
    "intervals": {"intervals"},
    "mask": {"jammed", "jammed_instants"},
}
# Scenario field -> dotted config key (to re-label the Scenario's own errors).
_FIELD_KEY = {"A": "system.A", "B": "system.B", "C": "system.C", "F": "system.F",
              "delta_t": "system.delta_t", "laplacian": "graph", "K": "gains.K",
              "R": "quantizer.R", "sigma": "quantizer.sigma", "theta0": "zoom.theta0",
              "gamma1": "zoom.gamma1", "gamma2": "zoom.gamma2", "x0": "initial.x0"}


class _Ctx:
    def __init__(self, source: str):
        self.source = source

    def err(self, key: str, msg: str) -> ConfigError:
        return ConfigError(key, msg, source=self.source)

    def table(self, data: dict, name: str, required: bool) -> dict:
        t = data.get(name)
        if t is None:
            if required:
                raise self.err(name, f"missing table [{name}]")
            return {}
        if not isinstance(t, dict):
            raise self.err(name, f"expected a table [{name}], got {type(t).__name__}")
        unknown = sorted(set(t) - SCHEMA[name])
        if unknown:
            raise self.err(f"{name}.{unknown[0]}", f"unknown key (allowed: {', '.join(sorted(SCHEMA[name]))})")
        for k in sorted(_REQUIRED.get(name, ())):
            if k not in t:
                raise self.err(f"{name}.{k}", "missing (required)")
        return t

    def real(self, key: str, v, *, minimum=None, strict=False, maximum=None) -> float:
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(float(v)):
            raise self.err(key, f"expected a finite real number, got {v!r}")
        v = float(v)
        if minimum is not None and ((strict and not v > minimum) or (not strict and not v >= minimum)):
            raise self.err(key, f"expected a real number {'>' if strict else '>='} {minimum:g}, got {v!r}")
        if maximum is not None and not v <= maximum:
            raise self.err(key, f"expected a real number <= {maximum:g}, got {v!r}")
        return v

    def integer(self, key: str, v, *, minimum: int) -> int:
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < minimum:
            raise self.err(key, f"expected an integer >= {minimum}, got {v!r}")
        return int(v)

    def matrix(self, key: str, v) -> np.ndarray:
        if isinstance(v, bool):
            raise self.err(key, f"expected a number or a list of rows of numbers, got {v!r}")
        if isinstance(v, numbers.Real):
            return np.array([[float(v)]])
        if not isinstance(v, list) or not v:
            raise self.err(key, f"expected a number or a non-empty list of rows, got {v!r}")
        # A flat list is a column (as in Scenario): x0 = [1.0, -0.6] for scalar agents.
        rows = v if isinstance(v[0], list) else [[x] for x in v]
        width = len(rows[0])
        for i, r in enumerate(rows):
            if not isinstance(r, list) or len(r) != width:
                raise self.err(key, f"row {i}: expected a list of {width} numbers, got {r!r}")
            for x in r:
                if isinstance(x, bool) or not isinstance(x, numbers.Real) or not math.isfinite(float(x)):
                    raise self.err(key, f"row {i}: expected finite numbers, got {x!r}")
        return np.array(rows, dtype=np.float64)


def _laplacian(ctx: _Ctx, g: dict) -> np.ndarray | sp.csr_matrix:
    has_l, has_e = "laplacian" in g, "edges" in g
    if has_l == has_e:
        raise ctx.err("graph", "expected exactly one of graph.laplacian or graph.edges")
    if has_l:
        if "agents" in g:
            raise ctx.err("graph.agents", "only allowed with graph.edges")
        return ctx.matrix("graph.laplacian", g["laplacian"])
    edges = g["edges"]
    if not isinstance(edges, list) or not edges:
        raise ctx.err("graph.edges", f"expected a non-empty list of [i, j] or [i, j, weight], got {edges!r}")
    parsed = []
    for q, e in enumerate(edges):
        if (not isinstance(e, list) or len(e) not in (2, 3)
                or any(isinstance(x, bool) or not isinstance(x, numbers.Integral) or x < 0 for x in e[:2])):
            raise ctx.err("graph.edges", f"edge {q}: expected [i, j] or [i, j, weight] with agent "
                                         f"indices >= 0, got {e!r}")
        w = 1.0 if len(e) == 2 else ctx.real(f"graph.edges[{q}] weight", e[2], minimum=0.0, strict=True)
        if e[0] == e[1]:
            raise ctx.err("graph.edges", f"edge {q}: self-loop {e!r}")
        parsed.append((int(e[0]), int(e[1]), w))
    n_max = max(max(i, j) for i, j, _ in parsed) + 1
    N = ctx.integer("graph.agents", g["agents"], minimum=2) if "agents" in g else n_max
    if N < n_max:
        raise ctx.err("graph.agents", f"expected an integer >= {n_max} (largest edge index + 1), got {N}")
    # Agents are numbered 0..N-1 and every one needs a link (the graph must be
    # connected): more agents than 2 * edges means a typo in an index, and the
    # Laplacian is built sparse, so a large index costs no dense N x N matrix.
    if N > 2 * len(parsed):
        raise ctx.err("graph.agents" if "agents" in g else "graph.edges",
                      f"{N} agents (largest edge index + 1 = {n_max}) but only {len(parsed)} edge(s): "
                      f"some agents would have no link (a typo in an agent index?)")
    seen = set()
    for i, j, _ in parsed:
        if (min(i, j), max(i, j)) in seen:
            raise ctx.err("graph.edges", f"edge [{i}, {j}] given twice")
        seen.add((min(i, j), max(i, j)))
    rows = [i for i, j, _ in parsed] + [j for i, j, _ in parsed]
    cols = [j for i, j, _ in parsed] + [i for i, j, _ in parsed]
    vals = [-w for _, _, w in parsed] * 2
    off = sp.csr_matrix((vals, (rows, cols)), shape=(N, N))
    degree = np.zeros(N)
    for i, j, w in parsed:  # in edge order, as the dense matrix summed them (same bits)
        degree[i] += w
        degree[j] += w
    L = (off + sp.diags(degree)).tocsr()
    return L.toarray() if N <= 2000 else L  # small graphs stay dense arrays, as before


def _dos(ctx: _Ctx, d: dict, horizon: float, steps: int, dt: float) -> tuple[DosSchedule, dict]:
    kind = d.get("kind", "none" if not d else None)
    if kind is None:
        raise ctx.err("dos.kind", f"missing (one of {', '.join(_DOS_KEYS)})")
    if not isinstance(kind, str) or kind not in _DOS_KEYS:
        raise ctx.err("dos.kind", f"expected one of {', '.join(repr(k) for k in _DOS_KEYS)}, got {kind!r}")
    extra = sorted(set(d) - {"kind"} - _DOS_KEYS[kind])
    if extra:
        raise ctx.err(f"dos.{extra[0]}", f"not a parameter of kind = {kind!r} "
                                         f"(allowed: {', '.join(sorted(_DOS_KEYS[kind])) or 'none'})")
    spec = {"kind": kind}
    try:
        if kind == "none":
            return DosSchedule.none(), spec
        if kind == "random":
            for k in ("n_intervals", "jammed_time", "seed"):
                if k not in d:
                    raise ctx.err(f"dos.{k}", "missing (required for kind = 'random'; the seed is "
                                              "required so that runs are reproducible)")
            q = ctx.integer("dos.n_intervals", d["n_intervals"], minimum=0)
            jt = ctx.real("dos.jammed_time", d["jammed_time"], minimum=0.0)
            seed = ctx.integer("dos.seed", d["seed"], minimum=0)
            placement = d.get("placement", "continuous")
            if placement not in ("continuous", "grid"):
                raise ctx.err("dos.placement", f"expected 'continuous' or 'grid', got {placement!r}")
            ql = d.get("quantize_lengths", False)
            if not isinstance(ql, bool):
                raise ctx.err("dos.quantize_lengths", f"expected true or false, got {ql!r}")
            kw = {k: ctx.real(f"dos.{k}", d[k], minimum=0.0, strict=(k == "concentration"))
                  for k in ("min_length", "min_gap", "concentration") if k in d}
            spec.update(n_intervals=q, jammed_time=jt, seed=seed, placement=placement,
                        quantize_lengths=ql, **kw)
            return random_schedule(horizon, q, jt, seed, delta_t=dt, placement=placement,
                                   quantize_lengths=ql, **kw), spec
        if kind == "periodic":
            for k in ("period", "duty_cycle"):
                if k not in d:
                    raise ctx.err(f"dos.{k}", "missing (required for kind = 'periodic')")
            period = ctx.real("dos.period", d["period"], minimum=0.0, strict=True)
            duty = ctx.real("dos.duty_cycle", d["duty_cycle"], minimum=0.0, maximum=1.0)
            phase = ctx.real("dos.phase", d.get("phase", 0.0), minimum=0.0)
            spec.update(period=period, duty_cycle=duty, phase=phase)
            return periodic(period, duty, horizon, phase=phase), spec
        if kind == "intervals":
            if "intervals" not in d:
                raise ctx.err("dos.intervals", "missing (required for kind = 'intervals')")
            iv = d["intervals"]
            if not isinstance(iv, list) or any(not isinstance(p, list) or len(p) != 2 for p in iv):
                raise ctx.err("dos.intervals", f"expected a list of [start, length] pairs, got {iv!r}")
            return DosSchedule([(ctx.real("dos.intervals", a), ctx.real("dos.intervals", b))
                                for a, b in iv]), spec
        # mask
        if ("jammed" in d) == ("jammed_instants" in d):
            raise ctx.err("dos", "kind = 'mask' needs exactly one of dos.jammed or dos.jammed_instants")
        if "jammed" in d:
            m = d["jammed"]
            if (not isinstance(m, list) or len(m) != steps + 1
                    or any(x not in (0, 1) or isinstance(x, float) for x in m)):
                raise ctx.err("dos.jammed", f"expected a list of steps+1 = {steps + 1} values 0/1 or "
                                            f"true/false, got {m if not isinstance(m, list) else f'{len(m)} values'!r}")
            mask = np.array([bool(x) for x in m])
        else:
            ks = d["jammed_instants"]
            if not isinstance(ks, list) or any(isinstance(k, bool) or not isinstance(k, numbers.Integral)
                                               or not 1 <= k <= steps for k in ks):
                raise ctx.err("dos.jammed_instants", f"expected a list of instants in 1..{steps}, got {ks!r}")
            mask = np.zeros(steps + 1, bool)
            mask[list(ks)] = True
        if mask[0]:
            raise ctx.err("dos.jammed", "instant 0 cannot be jammed (there is no transmission at k = 0)")
        return DosSchedule.from_steps(mask, dt), spec
    except ConfigError as exc:
        if exc.source:
            raise
        # The generators name their own arguments; horizon and delta_t come from
        # other tables of the file.
        key = {"horizon": "simulation.horizon", "delta_t": "system.delta_t"}.get(exc.field)
        if key is None:
            key = exc.field if exc.field.startswith("dos") else f"dos.{exc.field}"
        raise ctx.err(key, str(exc).split(": ", 1)[-1]) from exc


#: Longest ``name`` in UTF-8 bytes: ``<name>.npz`` must fit a file name (255 bytes).
MAX_NAME_BYTES = 200


def _check_name(ctx: _Ctx, name: str) -> None:
    """``name`` becomes file and directory names (``<out>/<name>.npz``, ``./<name>``):
    it must be one plain path component, so that no file lands outside ``--out``."""
    why = None
    if name in (".", ".."):
        why = "is a relative directory"
    elif any(c in name for c in "/\\"):
        why = "contains a path separator"
    elif any(ord(c) < 32 or ord(c) == 127 for c in name):
        why = "contains a control character (NUL, newline...)"
    elif name != name.strip():
        why = "has leading or trailing white space"
    elif len(name.encode("utf-8", "surrogatepass")) > MAX_NAME_BYTES:
        why = f"is longer than {MAX_NAME_BYTES} bytes"
    if why:
        raise ctx.err("name", f"{name!r} {why}; it names the output files, so it must be a plain file name "
                              "(no '/', '\\', '..', control characters)")


def parse_config(data: dict, source: str = "<config>") -> Example:
    """Build an :class:`~qcdos.examples.Example` from an already-parsed TOML dict."""
    ctx = _Ctx(source)
    unknown = sorted(set(data) - SCHEMA[""])
    if unknown:
        raise ctx.err(unknown[0], f"unknown key or table (allowed: {', '.join(sorted(SCHEMA['']))})")
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise ctx.err("name", f"expected a non-empty string, got {name!r}")
    _check_name(ctx, name)
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise ctx.err("description", f"expected a string, got {desc!r}")
    system = ctx.table(data, "system", True)
    graph = ctx.table(data, "graph", True)
    gains = ctx.table(data, "gains", True)
    quant = ctx.table(data, "quantizer", True)
    zoom = ctx.table(data, "zoom", True)
    init = ctx.table(data, "initial", True)
    sim = ctx.table(data, "simulation", True)
    dos_t = ctx.table(data, "dos", False)

    dt = ctx.real("system.delta_t", system.get("delta_t", 0.1), minimum=0.0, strict=True)
    A = ctx.matrix("system.A", system["A"])
    B = ctx.matrix("system.B", system["B"])
    C = ctx.matrix("system.C", system["C"])
    F = ctx.matrix("system.F", system["F"]) if "F" in system else None
    K = ctx.matrix("gains.K", gains["K"])
    L = _laplacian(ctx, graph)
    x0 = init["x0"]
    if not isinstance(x0, list) or not x0:
        raise ctx.err("initial.x0", f"expected a list (one entry or row per agent), got {x0!r}")
    x0 = ctx.matrix("initial.x0", x0)
    R = quant["R"]
    if isinstance(R, bool) or not isinstance(R, numbers.Integral) or R < 1:
        raise ctx.err("quantizer.R", f"expected an integer >= 1, got {R!r}")
    sigma = ctx.real("quantizer.sigma", quant["sigma"], minimum=0.0, strict=True)
    theta0 = ctx.real("zoom.theta0", zoom["theta0"], minimum=0.0, strict=True)
    g1 = ctx.real("zoom.gamma1", zoom["gamma1"], minimum=0.0, strict=True)
    g2 = ctx.real("zoom.gamma2", zoom["gamma2"], minimum=0.0, strict=True)
    try:
        sc = Scenario(A=A, B=B, C=C, K=K, F=F, laplacian=L, x0=x0, gamma1=g1, gamma2=g2,
                      theta0=theta0, sigma=sigma, R=int(R), delta_t=dt, name=name)
    except ConfigError as exc:
        key = _FIELD_KEY.get(exc.field, exc.field)
        raise ctx.err(key, str(exc).split(": ", 1)[-1]) from exc
    C_x0 = (ctx.real("initial.C_x0", init["C_x0"], minimum=0.0, strict=True) if "C_x0" in init
            else float(np.abs(sc.x0).max()) or 1.0)
    if C_x0 < float(np.abs(sc.x0).max()) - 1e-12:
        raise ctx.err("initial.C_x0", f"expected a bound >= max |x0| = {np.abs(sc.x0).max():g}, got {C_x0:g}")

    if ("horizon" in sim) == ("steps" in sim):
        raise ctx.err("simulation", "expected exactly one of simulation.horizon (seconds) or simulation.steps")
    if "steps" in sim:
        steps = ctx.integer("simulation.steps", sim["steps"], minimum=1)
        horizon = steps * dt
    else:
        horizon = ctx.real("simulation.horizon", sim["horizon"], minimum=0.0, strict=True)
        steps = int(round(horizon / dt))
        if steps < 1:
            raise ctx.err("simulation.horizon", f"expected at least one sampling period ({dt:g} s), got {horizon:g}")
        # The run simulates instants 1..steps and the design calculator averages
        # the DoS over [0, horizon]: both must cover the same instants.
        if abs(steps * dt - horizon) > 1e-9 * max(horizon, dt):
            raise ctx.err("simulation.horizon", f"expected a multiple of system.delta_t = {dt:g} s, got {horizon:g} "
                                                f"(nearest: {steps * dt:g}; or give simulation.steps)")
    sim_key = "simulation.steps" if "steps" in sim else "simulation.horizon"
    # Both `qcdos run` and `qcdos design` turn the DoS into a mask of steps+1
    # instants; the firmware's instant counter is 32-bit. Refused here, with the
    # key of the file, before any generator or mask allocates.
    if steps >= 2**32 - 1:
        raise ctx.err(sim_key, f"{steps} instants: must be < 2^32 - 1 (the packet's instant counter is 32-bit)")
    try:
        check_memory(MASK_BYTES_PER_INSTANT * (steps + 1), sim_key, f"the DoS mask of {steps} instants")
    except ConfigError as exc:
        raise ctx.err(sim_key, str(exc).split(": ", 1)[-1]) from None
    dos, spec = _dos(ctx, dos_t, horizon, steps, dt)
    return Example(name, sc, dos, steps, horizon, C_x0, desc, spec)


def read_toml(path) -> tuple[dict, str]:
    """Read a TOML file: its data and its path as text, every failure a ``ConfigError``.

    Raises
    ------
    ConfigError
        ``"file"`` (not a path, missing, a directory, unreadable, a NUL in the
        path) or ``"toml"`` (not UTF-8, not valid TOML, nested too deeply),
        with ``source`` = ``path``.
    """
    try:
        source = os.fspath(path)
    except TypeError:
        raise ConfigError("file", f"expected a path, got {type(path).__name__}") from None
    try:
        with open(source, "rb") as fh:
            data = _toml.load(fh)
    except FileNotFoundError:
        raise ConfigError("file", "not found", source=source) from None
    except IsADirectoryError:
        raise ConfigError("file", "is a directory, expected a TOML file", source=source) from None
    except OSError as exc:  # permission denied, I/O error, a path component that is a file...
        raise ConfigError("file", f"cannot be read: {exc.strerror or exc}", source=source) from None
    except UnicodeDecodeError as exc:
        raise ConfigError("toml", f"not UTF-8 text (byte {exc.start}: {exc.reason})", source=source) from None
    except _toml.TOMLDecodeError as exc:
        raise ConfigError("toml", f"not valid TOML: {exc}", source=source) from None
    except ValueError as exc:  # an embedded NUL byte in the path
        raise ConfigError("file", f"not a usable path: {exc}", source=source) from None
    except RecursionError:
        raise ConfigError("toml", "nested too deeply to parse", source=source) from None
    return data, source


def load_config(path) -> Example:
    """Read a TOML scenario file (see the module docstring for the layout).

    Raises
    ------
    ConfigError
        With ``source`` = ``path``, naming the key and what was expected
        (file and TOML errors as :func:`read_toml` gives them).
    """
    data, source = read_toml(path)
    return parse_config(data, source)

