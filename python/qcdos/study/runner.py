"""Running a study: cells computed locally or on Dask, stored as each one finishes.

Storage (one study directory)
-----------------------------
``study.json``
    The study's name, its configuration hash and the normalised configuration.
    A directory holding another configuration is refused
    (:class:`~qcdos.errors.ConfigError`), never mixed.
``cells/<key>.csv``
    The rows of one finished cell (one row per run), written to a temporary
    file and renamed: a cell file is complete or absent, so a study killed at
    any moment resumes with the cells it had not finished. ``<key>`` is a hash
    of the cell's parameters and seeds (:attr:`Cell.key`); threshold searches
    store their evaluations the same way, so an evaluation that equals a grid
    cell is read, not rerun.
``computed.log``
    One line per cell computed (``<key> <pid>``), appended when its file is in
    place: how many cells each run of the study actually computed.
``table.csv``
    The whole grid's table, rewritten when the grid is complete.

Floats are written with Python's shortest round-trip repr and read back with
:func:`read_table` (exact float parsing), so a reloaded table is bit for bit the
computed one.

Interruption hook
-----------------
``run_study(..., stop_after=k)`` (or the environment variable
``QCDOS_STUDY_STOP_AFTER=k``, read by :func:`run_study` when ``stop_after`` is
None) raises :class:`StudyInterrupted` after ``k`` cells were computed and
stored, as if the process had been killed there: the tests use it, and a user
can use it to run a large study in slices.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np

from ..batch import SUMMARY_FIELDS, simulate_runs
from ..dos_families import family_masks, mask_statistics
from ..errors import ConfigError
from .spec import Cell, StudySpec, canonical

__all__ = ["read_table", "StudyStore", "StudyInterrupted", "compute_cell", "run_study", "run_cells", "STORE_FORMAT",
           "DOS_COLUMNS"]

STORE_FORMAT = 1
#: Measured DoS statistics of each run's mask (:func:`qcdos.dos_families.mask_statistics`).
DOS_COLUMNS = ("dos_jammed_instants", "dos_bursts", "dos_jammed_fraction", "dos_delta_over_tau_D", "dos_level",
               "dos_max_consecutive_jammed")


class StudyInterrupted(RuntimeError):
    """Raised by the interruption hook after the requested number of cells."""


def _pandas():
    try:
        import pandas as pd
    except ImportError as exc:  # pragma: no cover - pandas is in the "study" extra
        raise ImportError('qcdos.study needs pandas: pip install "qcdos[study]"') from exc
    return pd


def read_table(path):
    """A table file written by a study, read back bit for bit (floats round-trip:
    pandas >= 3 parses them exactly by default, older versions are asked to)."""
    pd = _pandas()
    exact = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}
    return pd.read_csv(path, **exact)


def _cell_value(v):
    """A parameter value as a table entry: scalars as they are, matrices/edge lists as JSON."""
    v = canonical(v)
    return json.dumps(v) if isinstance(v, (list, dict)) else v


def compute_cell(spec: StudySpec, cell: Cell, threads: int | None = None):
    """The rows of one cell: one run per seed of ``cell``, as a pandas DataFrame.

    Columns: the cell's parameters (``cell.params``), ``seed``, ``cell_key``,
    every :data:`qcdos.batch.SUMMARY_FIELDS` entry and :data:`DOS_COLUMNS`.
    """
    pd = _pandas()
    sc = spec.scenario_for(cell.scenario)
    masks = family_masks(cell.family, cell.dos, spec.steps, sc.delta_t, list(cell.seeds))
    res = simulate_runs(sc, spec.steps, np.asarray(masks, dtype=bool), mode=spec.mode, dtype=np.dtype(spec.dtype),
                        threads=threads, **spec.verdict)
    st = mask_statistics(masks)
    cols = {name: [_cell_value(v)] * len(cell.seeds) for name, v in cell.params.items()}
    cols["seed"] = np.asarray(cell.seeds, dtype=np.int64)
    cols["cell_key"] = [cell.key] * len(cell.seeds)
    for f in SUMMARY_FIELDS:
        cols[f] = np.asarray(res[f])
    for c in DOS_COLUMNS:
        cols[c] = np.asarray(st[c[4:]])
    return pd.DataFrame(cols)


class StudyStore:
    """The files of one study directory (see the module docstring)."""

    def __init__(self, directory, spec: StudySpec, stop_after: int | None = None):
        self.dir = Path(directory)
        self.spec = spec
        self.stop_after = _stop_after(stop_after)
        self.computed_here = 0  # cells this object computed and stored
        self.cells_dir = self.dir / "cells"
        meta = self.dir / "study.json"
        if meta.exists():
            try:
                stored = json.loads(meta.read_text())
            except (OSError, ValueError) as exc:
                raise ConfigError("out", f"{meta}: unreadable study file ({exc})") from None
            if stored.get("config_hash") != spec.config_hash:
                raise ConfigError("out", f"{self.dir} holds a different study (config hash "
                                         f"{str(stored.get('config_hash'))[:12]}..., this one is "
                                         f"{spec.config_hash[:12]}...): results would be mixed; use another "
                                         "directory or remove it")
        else:
            self.cells_dir.mkdir(parents=True, exist_ok=True)
            tmp = meta.with_suffix(".json.tmp")
            tmp.write_text(json.dumps({"format": STORE_FORMAT, "name": spec.name, "config_hash": spec.config_hash,
                                       "config": spec.source}, indent=2, default=str) + "\n")
            os.replace(tmp, meta)
        self.cells_dir.mkdir(parents=True, exist_ok=True)

    def path(self, cell: Cell) -> Path:
        return self.cells_dir / f"{cell.key}.csv"

    def has(self, cell: Cell) -> bool:
        return self.path(cell).exists()

    def write(self, cell: Cell, frame) -> None:
        """Store a finished cell atomically and log it."""
        path = self.path(cell)
        tmp = path.with_suffix(f".csv.{os.getpid()}.tmp")
        frame.to_csv(tmp, index=False)
        os.replace(tmp, path)
        with open(self.dir / "computed.log", "a") as log:
            log.write(f"{cell.key} {os.getpid()}\n")
        self.computed_here += 1

    def check_stop(self) -> None:
        """The interruption hook: raise once ``stop_after`` cells were computed here."""
        if self.stop_after is not None and self.computed_here >= self.stop_after:
            raise StudyInterrupted(f"stopped after {self.computed_here} computed cells (stop_after hook)")

    def read(self, cell: Cell):
        pd = _pandas()
        return read_table(self.path(cell))

    def computed(self) -> list[str]:
        """Keys logged in ``computed.log``, one per computed cell, in order."""
        log = self.dir / "computed.log"
        return [line.split()[0] for line in log.read_text().splitlines() if line.strip()] if log.exists() else []

    def table(self, cells: list[Cell]):
        pd = _pandas()
        return pd.concat([self.read(c) for c in cells], ignore_index=True)


def _stop_after(stop_after):
    if stop_after is None:
        env = os.environ.get("QCDOS_STUDY_STOP_AFTER")
        if env is None:
            return None
        try:
            stop_after = int(env)
        except ValueError:
            raise ConfigError("QCDOS_STUDY_STOP_AFTER", f"expected an integer, got {env!r}") from None
    if isinstance(stop_after, bool) or not isinstance(stop_after, int) or stop_after < 0:
        raise ConfigError("stop_after", f"expected an integer >= 0, got {stop_after!r}")
    return stop_after


def run_cells(spec: StudySpec, store: StudyStore, cells: list[Cell], *, scheduler=None, progress=None,
              threads=None, desc="cells") -> int:
    """Compute the cells of ``cells`` that ``store`` does not hold yet; returns how many were computed.

    ``scheduler``: None (local: the C++ threads of simulate_many, one cell at a
    time), a Dask scheduler address (``"tcp://host:8786"``) or a
    ``distributed.Client``; Dask runs one cell per task with one thread each.
    """
    todo = list({c.key: c for c in cells if not store.has(c)}.values())
    if progress is None:
        progress = sys.stderr.isatty()
    from tqdm import tqdm

    done = 0
    with tqdm(total=len(todo), desc=desc, unit="cell", disable=not progress or not todo, leave=False) as bar:
        if scheduler is None:
            for cell in todo:
                store.check_stop()
                store.write(cell, compute_cell(spec, cell, threads or spec.threads))
                done += 1
                bar.update(1)
        else:
            done = _run_dask(spec, store, todo, scheduler, bar)
    return done


def _run_dask(spec, store, todo, scheduler, bar) -> int:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:
        raise ImportError('a Dask scheduler needs the "distributed" package: pip install "qcdos[study]"') from exc
    own = not isinstance(scheduler, Client)
    client = Client(scheduler) if own else scheduler
    done = 0
    try:
        # The key names the study too: two studies on one cluster may share cell parameters.
        futures = {client.submit(compute_cell, spec, cell, 1, pure=False,
                                 key=f"qcdos-cell-{spec.config_hash[:12]}-{cell.key}"): cell
                   for cell in todo}
        for fut in as_completed(futures):
            cell = futures[fut]
            store.write(cell, fut.result())
            done += 1
            bar.update(1)
            if done < len(todo):
                try:
                    store.check_stop()
                except StudyInterrupted:
                    for other in futures:
                        other.cancel()
                    raise
    finally:
        if own:
            client.close()
    return done


def run_study(spec: StudySpec, out, *, scheduler=None, progress=None, threads=None, stop_after=None,
              thresholds: bool = True):
    """Run (or resume, or reload) a study into directory ``out``; returns a :class:`StudyResult`.

    Cells already stored are read, not rerun; a directory of another study is
    refused. With ``thresholds`` the searches of ``spec.thresholds`` run
    afterwards (:mod:`qcdos.study.thresholds`), their evaluations stored as cells.
    """
    from .result import StudyResult

    store = StudyStore(out, spec, stop_after=stop_after)
    cells = spec.cells()
    computed = run_cells(spec, store, cells, scheduler=scheduler, progress=progress, threads=threads,
                         desc=spec.name)
    table = store.table(cells)
    table.to_csv(store.dir / "table.csv.tmp", index=False)
    os.replace(store.dir / "table.csv.tmp", store.dir / "table.csv")
    result = StudyResult(spec, table, store=store, computed=computed)
    if thresholds and spec.thresholds["searches"]:
        from .thresholds import run_thresholds

        result.thresholds = run_thresholds(spec, store, scheduler=scheduler, progress=progress, threads=threads)
    return result
