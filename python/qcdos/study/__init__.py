"""Studies: how much DoS, how few bits, how small a gamma2 a system really tolerates.

A study sweeps a grid of scenario parameters x DoS family parameters x seeds
with the batch simulator, stores one table file per finished cell (a killed
study resumes where it stopped, a finished one reloads without rerunning),
measures thresholds by bisection with binomial confidence intervals, and sets
them beside the design calculator's certified values. See ``docs/studies.md``.

>>> from qcdos.study import load_study, run_study          # doctest: +SKIP
>>> result = run_study(load_study("examples/study_paper_general.toml"), "out/")
>>> result.table.groupby(["R", "dos.fraction"])["consensus"].mean()

Needs pandas (``pip install "qcdos[study]"``, which also brings ``distributed``
for Dask clusters); figures need matplotlib.
"""

from .result import GridView, StudyResult, proportion_ci
from .runner import StudyInterrupted, StudyStore, compute_cell, run_study
from .spec import Cell, StudySpec, build_scenario, load_study, parse_study
from .thresholds import Evaluation, Threshold, data_rate_floor, run_thresholds

__all__ = ["Cell", "Evaluation", "GridView", "StudyInterrupted", "StudyResult", "StudySpec", "StudyStore",
           "Threshold", "build_scenario", "compute_cell", "data_rate_floor", "load_study", "parse_study",
           "proportion_ci", "run_study", "run_thresholds"]
