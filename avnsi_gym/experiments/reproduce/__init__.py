"""Regenerate every result of the paper's experiment section in simulation (``avnsi-gym reproduce``).

What runs (camera ``i`` is drawn from reset seed ``i``, ``i = 0 .. cameras-1``; camera 0 gives the figures):

* Task 1 (``NullSpaceReach-v0``, scenario ``paper_task1_coworker``, the ``paper`` operator), adaptive: the
  whole episode (40 s; ``quick``: until 1 s after the operator's input ends) for **every** camera, so the
  max error while the human input is active is taken over all cameras.
* Task 1 without adaptation (``adaptation=False``): the first ``STATS_WINDOW_S`` (10 s) for every camera.
  Times to ``|e| < 5 px`` and ``< 1 px`` (``episodes.settling_time_s``) are computed on the first
  ``STATS_WINDOW_S`` of *both* variants, so they are comparable ("settled and stayed below through 10 s").
* Task 1 adaptive with the ``none`` operator for camera 0 (what the human input changes).
* Task 2 (``NullSpaceTrack-v0``, scenario ``paper_task2_toolbox``, ``paper`` operator), adaptive and
  without adaptation, the whole episode (70 s; ``quick``: one lap plus ``QUICK_TASK2_EXTRA_S``) for every
  camera; RMS and max error after the first lap (``t > circle_t0_s + circle_period_s``). Adaptive with the
  ``none`` operator on the first ``NO_INPUT_CAMERAS`` (10) cameras, to measure what the human input changes.
* Sensitivity to the depth adaptation gain: Task 1 (first ``STATS_WINDOW_S``) and Task 2 (whole episode),
  adaptive with the ``paper`` operator, on every camera, with ``L_z`` scaled by each of
  ``SENSITIVITY_L_Z_FACTORS`` (the paper's ``L_z`` has no unit, so the value the runs use is a calibration,
  not a figure of the paper: this shows what it decides).

Episodes run in parallel processes (one per core). Outputs in ``out_dir``: PNG figures, ``results.json``
and ``report.md`` (every number in it is computed here; the paper's statements are quoted beside them).

Modules: ``plan`` (constants and the job list), ``episode`` (running one job and its summary), ``aggregate``
(statistics over the cameras), ``results`` (the typed results; results.json is their ``asdict``), ``figures``,
``report`` (report.md) and ``runner`` (:func:`run_reproduce`).
"""

from avnsi_gym.experiments.reproduce.plan import QUICK_CAMERAS, STATS_WINDOW_S, Job
from avnsi_gym.experiments.reproduce.report import render_report
from avnsi_gym.experiments.reproduce.results import ReproduceResults
from avnsi_gym.experiments.reproduce.runner import run_reproduce

__all__ = ["QUICK_CAMERAS", "STATS_WINDOW_S", "Job", "ReproduceResults", "render_report", "run_reproduce"]
