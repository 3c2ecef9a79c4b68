"""A study: a base scenario, a grid of scenario and DoS parameters, seeds, a verdict.

A :class:`StudySpec` is built from a dict (:func:`parse_study`) or a TOML file
(:func:`load_study`, layout in ``docs/studies.md``) and expands into
:class:`Cell` objects, one per point of the grid. A cell holds everything its
runs need (the scenario overrides, the DoS family parameters, the seeds), so
it can be computed anywhere (a Dask worker) from the spec and its parameters.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import numbers
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from ..batch import CONSENSUS_THRESHOLD, DIVERGENCE_RATIO, check_verdict
from ..dos_families import FAMILIES
from ..errors import ConfigError

__all__ = ["StudySpec", "Cell", "parse_study", "load_study", "SCENARIO_AXES", "GRAPH_KINDS", "build_scenario"]

#: Scenario parameters a study may set or sweep ([grid] keys).
SCENARIO_AXES = ("gamma1", "gamma2", "R", "sigma", "theta0", "K", "K_scale", "N", "graph")
#: Named graphs of the ``graph`` axis (with ``N`` agents).
GRAPH_KINDS = ("star", "ring", "path", "complete")
_STUDY_KEYS = {"steps", "seeds", "seed_start", "mode", "dtype", "threads", "x0_seed"}
_VERDICT_KEYS = {"threshold", "divergence", "allow_overflow"}
_TOP_KEYS = {"name", "description", "scenario", "study", "verdict", "grid", "dos", "thresholds"}
_THRESHOLD_KINDS = ("fraction", "level", "R", "gamma2")
_THRESHOLD_KEYS = {"target", "confidence", "seeds"} | set(_THRESHOLD_KINDS)


def canonical(value):
    """JSON-ready, order-independent form of a parameter value (for hashing and CSV)."""
    if isinstance(value, (np.generic,)):
        value = value.item()
    if isinstance(value, Mapping):
        return {str(k): canonical(v) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [canonical(v) for v in value]
    return value


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(canonical(obj), sort_keys=True, allow_nan=True).encode()).hexdigest()


@dataclass(frozen=True)
class Cell:
    """One point of the grid: parameter values (axes and fixed ones), the seeds."""

    index: int
    scenario: dict
    dos: dict
    seeds: tuple
    family: str = "none"

    @property
    def params(self) -> dict:
        """The swept values of this cell, ``{axis: value}`` (DoS axes prefixed ``dos.``)."""
        out = {k: v for k, v in self.scenario.items()}
        out.update({f"dos.{k}": v for k, v in self.dos.items()})
        return out

    @property
    def key(self) -> str:
        """A content hash of the cell (parameters and seeds): its file name in a study directory."""
        return _digest({"scenario": self.scenario, "family": self.family, "dos": self.dos,
                        "seeds": list(self.seeds)})[:16]


@dataclass
class StudySpec:
    """Everything a study needs; see :func:`parse_study` for the fields."""

    name: str
    base: object  # qcdos.examples.Example
    base_path: str | None
    steps: int
    seeds: tuple
    mode: str
    dtype: str
    threads: int | None
    x0_seed: int
    verdict: dict
    family: str
    fixed_scenario: dict
    fixed_dos: dict
    axes: dict  # ordered: scenario axes, then "dos.<name>" axes
    thresholds: dict
    description: str = ""
    source: dict = field(default_factory=dict)

    @property
    def config_hash(self) -> str:
        """Hash of the normalised configuration (base scenario included): a study directory
        refuses a different one."""
        return _digest(self.source)

    @property
    def axis_names(self) -> list:
        return list(self.axes)

    @property
    def shape(self) -> tuple:
        return tuple(len(v) for v in self.axes.values())

    def cells(self) -> list[Cell]:
        """The grid, in row-major order of the axes."""
        out = []
        names = list(self.axes)
        for r, values in enumerate(itertools.product(*self.axes.values())):
            sc = dict(self.fixed_scenario)
            dos = dict(self.fixed_dos)
            for name, v in zip(names, values):
                if name.startswith("dos."):
                    dos[name[4:]] = v
                else:
                    sc[name] = v
            out.append(Cell(r, sc, dos, self.seeds, self.family))
        return out

    def scenario_for(self, overrides: Mapping):
        """The base scenario with ``overrides`` applied (see :func:`build_scenario`)."""
        return build_scenario(self.base.scenario, overrides, self.base.C_x0, self.x0_seed)


def _graph_laplacian(kind, N: int) -> np.ndarray:
    import networkx as nx

    if isinstance(kind, str):
        if kind not in GRAPH_KINDS:
            raise ConfigError("grid.graph", f"expected one of {', '.join(GRAPH_KINDS)} or an edge list, got {kind!r}")
        g = {"star": nx.star_graph(N - 1), "ring": nx.cycle_graph(N), "path": nx.path_graph(N),
             "complete": nx.complete_graph(N)}[kind]
    else:
        try:
            edges = [(int(i), int(j)) for i, j in kind]
        except (TypeError, ValueError):
            raise ConfigError("grid.graph", f"expected a graph name or a list of [i, j] edges, got {kind!r}") from None
        g = nx.Graph()
        g.add_nodes_from(range(N))
        g.add_edges_from(edges)
        if g.number_of_nodes() != N:
            raise ConfigError("grid.graph", f"edge list mentions {g.number_of_nodes()} agents, N is {N}")
    return nx.laplacian_matrix(g, nodelist=range(N)).toarray().astype(np.float64)


def build_scenario(base, overrides: Mapping, C_x0: float, x0_seed: int = 0):
    """``base`` with scenario parameters replaced.

    ``gamma1``, ``gamma2``, ``R``, ``sigma``, ``theta0``: the values; ``K``: a
    matrix; ``K_scale``: a factor on the base (or given) ``K``; ``N`` and
    ``graph`` (a name of :data:`GRAPH_KINDS` or an edge list): a new graph.
    With ``N`` different from the base, ``x0`` is drawn uniformly in
    ``[-C_x0, C_x0]`` from ``numpy.random.default_rng(x0_seed)``.
    """
    changes = {k: overrides[k] for k in ("gamma1", "gamma2", "R", "sigma", "theta0") if k in overrides}
    if "R" in changes and isinstance(changes["R"], float) and changes["R"].is_integer():
        changes["R"] = int(changes["R"])
    K = np.asarray(overrides["K"], dtype=np.float64) if "K" in overrides else base.K
    if "K_scale" in overrides:
        K = float(overrides["K_scale"]) * K
    if "K" in overrides or "K_scale" in overrides:
        changes["K"] = K
    if "N" in overrides or "graph" in overrides:
        N = int(overrides.get("N", base.N))
        if N < 2:
            raise ConfigError("grid.N", f"expected at least 2 agents, got {N}")
        kind = overrides.get("graph", "star")
        changes["laplacian"] = _graph_laplacian(kind, N)
        if N != base.N:
            changes["x0"] = np.random.default_rng(x0_seed).uniform(-C_x0, C_x0, (N, base.n))
    if not changes:
        return base
    try:
        return base.replace(**changes)
    except ConfigError as exc:
        raise ConfigError(f"grid.{exc.field}", str(exc).split(": ", 1)[-1]) from exc


def _values(field_: str, v) -> list:
    """An axis (a non-empty list) or a fixed value (anything else) as a list of values."""
    if isinstance(v, list):
        if not v:
            raise ConfigError(field_, "an axis needs at least one value")
        return v
    return [v]


def _is_axis(name: str, v) -> bool:
    # K is a matrix (a list of lists): one K is fixed, a list of matrices is an axis.
    # graph: an edge list is a list of pairs; a list of names / edge lists is an axis.
    if name == "K":
        return isinstance(v, list) and bool(v) and isinstance(v[0], list) and bool(v[0]) and isinstance(v[0][0], list)
    if name == "graph":
        return isinstance(v, list) and bool(v) and (isinstance(v[0], str) or
                                                    (isinstance(v[0], list) and v[0] and isinstance(v[0][0], list)))
    return isinstance(v, list)


def parse_study(data: Mapping, source: str = "<study>", base_dir: str | os.PathLike | None = None) -> StudySpec:
    """Build a :class:`StudySpec` from a parsed TOML dict.

    Keys: ``name``, ``description``; ``scenario`` (path of a scenario TOML
    file, relative to ``base_dir``; its ``[dos]`` is ignored); ``[study]``
    ``steps`` (default: the scenario's), ``seeds`` (count per cell, default
    100), ``seed_start`` (0), ``mode`` ("shared"), ``dtype`` ("float64"),
    ``threads``, ``x0_seed``; ``[verdict]`` ``threshold``, ``divergence``,
    ``allow_overflow`` (:func:`qcdos.batch.classify`); ``[grid]`` scenario
    parameters (:data:`SCENARIO_AXES`), a list is an axis; ``[dos]`` ``family``
    (:data:`qcdos.dos_families.FAMILIES`) and its parameters, a list is an
    axis; ``[thresholds]`` ``target``, ``confidence``, ``seeds`` and one table
    per search (``fraction``, ``level``, ``R``, ``gamma2``) holding the fixed
    parameters of that search (see :mod:`qcdos.study.thresholds`).
    """
    from ..config import load_config

    def err(key, msg):
        return ConfigError(key, msg, source=source)

    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise err(unknown[0], f"unknown key or table (allowed: {', '.join(sorted(_TOP_KEYS))})")
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise err("name", f"expected a non-empty string, got {name!r}")
    scen = data.get("scenario")
    if not isinstance(scen, str):
        raise err("scenario", "expected the path of a scenario TOML file (e.g. \"paper_general.toml\")")
    path = Path(base_dir or ".") / scen
    try:
        base = load_config(path)
    except ConfigError as exc:
        raise err("scenario", str(exc)) from exc  # names the scenario file and its key

    def table(key):
        t = data.get(key, {})
        if not isinstance(t, Mapping):
            raise err(key, f"expected a table, got {t!r}")
        return dict(t)

    study, verdict, grid, dos, thr = (table(k) for k in ("study", "verdict", "grid", "dos", "thresholds"))
    for tname, t, allowed in (("study", study, _STUDY_KEYS), ("verdict", verdict, _VERDICT_KEYS),
                              ("thresholds", thr, _THRESHOLD_KEYS), ("grid", grid, set(SCENARIO_AXES))):
        bad = sorted(set(t) - allowed)
        if bad:
            raise err(f"{tname}.{bad[0]}", f"unknown key (allowed: {', '.join(sorted(allowed))})")

    def integer(key, v, lo):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < lo:
            raise err(key, f"expected an integer >= {lo}, got {v!r}")
        return int(v)

    steps = integer("study.steps", study.get("steps", base.steps), 1)
    count = integer("study.seeds", study.get("seeds", 100), 1)
    start = integer("study.seed_start", study.get("seed_start", 0), 0)
    mode = study.get("mode", "shared")
    # "unquantized": the same cells with exact communication (qcdos.simulate's baseline mode),
    # so quantization's cost is measured on the same DoS masks.
    if mode not in ("shared", "faithful", "unquantized"):
        raise err("study.mode", f"expected 'shared', 'faithful' or 'unquantized', got {mode!r}")
    dtype = study.get("dtype", "float64")
    if dtype not in ("float64", "float32"):
        raise err("study.dtype", f"expected 'float64' or 'float32', got {dtype!r}")
    threads = study.get("threads")
    if threads is not None:
        threads = integer("study.threads", threads, 1)
    x0_seed = integer("study.x0_seed", study.get("x0_seed", 0), 0)
    try:
        thr_, div_, allow_ = check_verdict(verdict.get("threshold", CONSENSUS_THRESHOLD),
                                            verdict.get("divergence", DIVERGENCE_RATIO),
                                            verdict.get("allow_overflow", True))
    except ConfigError as exc:
        raise err(f"verdict.{exc.field}", str(exc).split(": ", 1)[-1]) from exc

    family = dos.pop("family", "none")
    if family not in FAMILIES:
        raise err("dos.family", f"expected one of {', '.join(map(repr, FAMILIES))}, got {family!r}")
    bad = sorted(set(dos) - set(FAMILIES[family]))
    if bad:
        raise err(f"dos.{bad[0]}", f"not a parameter of the {family!r} family "
                                   f"(parameters: {', '.join(FAMILIES[family]) or 'none'})")
    for pname, default in FAMILIES[family].items():
        if default is None and pname not in dos:
            raise err(f"dos.{pname}", f"the {family!r} family needs it")

    axes, fixed_sc, fixed_dos = {}, {}, {}
    for k, v in grid.items():
        if _is_axis(k, v):
            axes[k] = _values(f"grid.{k}", v)
        else:
            fixed_sc[k] = v
    for k, v in dos.items():
        if isinstance(v, list):
            axes[f"dos.{k}"] = _values(f"dos.{k}", v)
        else:
            fixed_dos[k] = v

    target = thr.get("target", 0.9)
    if isinstance(target, bool) or not isinstance(target, numbers.Real) or not 0 < float(target) < 1:
        raise err("thresholds.target", f"expected a probability in (0, 1), got {target!r}")
    conf = thr.get("confidence", 0.95)
    if isinstance(conf, bool) or not isinstance(conf, numbers.Real) or not 0 < float(conf) < 1:
        raise err("thresholds.confidence", f"expected a level in (0, 1), got {conf!r}")
    searches = {}
    for kind in _THRESHOLD_KINDS:
        if kind in thr:
            t = thr[kind]
            if not isinstance(t, Mapping):
                raise err(f"thresholds.{kind}", f"expected a table of fixed parameters, got {t!r}")
            searches[kind] = dict(t)
    thresholds = {"target": float(target), "confidence": float(conf),
                  "seeds": integer("thresholds.seeds", thr.get("seeds", count), 1), "searches": searches}

    normalised = {"name": name, "base": {"path": os.fspath(path), "sha256": hashlib.sha256(path.read_bytes()).hexdigest()},
                  "steps": steps, "seeds": [start, count], "mode": mode, "dtype": dtype, "x0_seed": x0_seed,
                  "verdict": {"threshold": thr_, "divergence": div_, "allow_overflow": allow_},
                  "family": family, "grid": grid, "dos": dos, "thresholds": thresholds}
    # The base file's path may differ between machines: only its content is hashed.
    hashed = copy.deepcopy(normalised)
    hashed["base"].pop("path")
    spec = StudySpec(name=name, base=base, base_path=os.fspath(path), steps=steps,
                     seeds=tuple(range(start, start + count)), mode=mode, dtype=dtype, threads=threads,
                     x0_seed=x0_seed, verdict={"threshold": thr_, "divergence": div_, "allow_overflow": allow_},
                     family=family, fixed_scenario=fixed_sc, fixed_dos=fixed_dos, axes=axes,
                     thresholds=thresholds, description=str(data.get("description", "")), source=hashed)
    # Validate every cell's scenario now (a typo in an axis fails before any run).
    for cell in spec.cells():
        spec.scenario_for(cell.scenario)
    return spec


def load_study(path) -> StudySpec:
    """Read a study TOML file; the scenario path inside is relative to the file."""
    from ..config import read_toml

    data, source = read_toml(path)
    return parse_study(data, source, base_dir=Path(source).parent)
