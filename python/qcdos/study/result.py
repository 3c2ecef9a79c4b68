"""The result of a study: the tidy table, per-cell aggregates, a labelled grid view."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..batch import OUTCOMES, classify
from ..errors import ConfigError

__all__ = ["StudyResult", "GridView", "proportion_ci"]


def proportion_ci(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Clopper-Pearson interval of a binomial proportion (``scipy.stats.binomtest``)."""
    from scipy.stats import binomtest

    if trials == 0:
        return (0.0, 1.0)
    ci = binomtest(int(successes), int(trials)).proportion_ci(confidence_level=confidence, method="exact")
    return (float(ci.low), float(ci.high))


@dataclass
class GridView:
    """A labelled array: ``values[i0, i1, ...]`` at ``coords[dims[0]][i0]``, ...

    The rectangular view of a study (:meth:`StudyResult.grid`); ``sel``
    picks by label.
    """

    dims: tuple
    coords: dict
    values: np.ndarray

    def sel(self, **labels):
        """The sub-array at the given labels (dimension names with dots may be passed as
        a dict: ``view.sel(**{"dos.fraction": 0.2})``)."""
        index = []
        for d in self.dims:
            if d in labels:
                matches = [i for i, c in enumerate(self.coords[d]) if c == labels[d]]
                if not matches:
                    raise ConfigError(d, f"no label {labels[d]!r} (labels: {self.coords[d]})")
                index.append(matches[0])
            else:
                index.append(slice(None))
        return self.values[tuple(index)]


@dataclass
class StudyResult:
    """A study's rows and what is derived from them.

    Attributes
    ----------
    spec : StudySpec
    table : pandas.DataFrame
        One row per run (see :func:`qcdos.study.runner.compute_cell`).
    computed : int
        Cells computed by the call that returned this result (0: all reloaded).
    thresholds : dict
        The threshold searches' results by kind (:class:`~qcdos.study.thresholds.Threshold`).
    """

    spec: object
    table: object
    store: object = None
    computed: int = 0
    thresholds: dict = field(default_factory=dict)

    @property
    def axes(self) -> list:
        """The swept parameters, in grid order."""
        return list(self.spec.axes)

    def judged(self, **verdict):
        """The table with its verdict fields recomputed for another verdict
        (``threshold``, ``divergence``, ``allow_overflow``; :func:`qcdos.batch.classify`),
        without rerunning anything."""
        t = self.table.copy()
        for k, v in classify({c: t[c].to_numpy() for c in t.columns}, **verdict).items():
            t[k] = v
        return t

    def cells(self, confidence: float = 0.95, table=None):
        """One row per cell: the axis values, ``runs``, ``consensus`` (count),
        ``p`` (fraction), ``ci_low``/``ci_high`` (Clopper-Pearson) and the count of every outcome."""
        import pandas as pd

        t = self.table if table is None else table
        keys = self.axes or ["cell_key"]
        rows = []
        for values, grp in t.groupby(keys, sort=False, dropna=False):
            values = values if isinstance(values, tuple) else (values,)
            k, n = int(grp["consensus"].sum()), len(grp)
            lo, hi = proportion_ci(k, n, confidence)
            row = dict(zip(keys, values), runs=n, consensus=k, p=k / n, ci_low=lo, ci_high=hi)
            counts = grp["outcome"].value_counts()
            row.update({o: int(counts.get(o, 0)) for o in OUTCOMES})
            row["dos_level"] = float(grp["dos_level"].mean())
            row["dos_delta_over_tau_D"] = float(grp["dos_delta_over_tau_D"].mean())
            rows.append(row)
        return pd.DataFrame(rows)

    def grid(self, field: str = "consensus", agg: str = "mean") -> GridView:
        """The rectangular view: ``agg`` of ``field`` over the seeds of every cell,
        shaped by the axes (``agg="none"`` keeps the seeds as a last dimension)."""
        if agg not in ("mean", "sum", "none"):
            raise ConfigError("agg", f"expected 'mean', 'sum' or 'none', got {agg!r}")
        t = self.table
        if field not in t.columns:
            raise ConfigError("field", f"no column {field!r}")
        dims = tuple(self.axes)
        coords = {d: [v for v in self.spec.axes[d]] for d in dims}
        shape = tuple(len(coords[d]) for d in dims)
        seeds = len(self.spec.seeds)
        vals = t[field].to_numpy().reshape(shape + (seeds,))  # rows are stored in grid order, seed last
        if agg == "none":
            return GridView(dims + ("seed",), dict(coords, seed=list(self.spec.seeds)), vals)
        out = vals.astype(np.float64).mean(axis=-1) if agg == "mean" else vals.astype(np.float64).sum(axis=-1)
        return GridView(dims, coords, out)
