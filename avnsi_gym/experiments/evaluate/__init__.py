"""Batch evaluation: operators x scenarios x episodes, resumable, with Wilson intervals of rates, bootstrap
confidence intervals of means and the oracle bound's labels.

``run_evaluation(env_id, operators, scenarios, episodes, seed, ...)`` runs every episode of the grid and
writes into ``out_dir``:

* ``episodes.csv``: one row per episode: ``operator, scenario, split, episode, seed, env`` and every key
  of the env's episode safety summary (``info["episode_safety"]``). Each row is appended, flushed and
  fsync'd as its episode finishes; when the grid is complete the file is rewritten atomically in a
  canonical order (operator, scenario, split, episode), so its content does not depend on the number of
  workers, the backend or on interruptions.
* ``summary.csv``, ``summary.md``: per operator x scenario (and per scenario group, pooled): episodes; the rates
  -- collision rate (fraction of episodes with ``collision_count > 0``), the collision rate on the episodes the
  oracle bound labels avoidable, the unsafe-contact rate (``unsafe_contact``) -- each with its 95 % Wilson score
  interval and ``k/n`` (a pooled row pools the counts); means of min clearance, time below the safety margin, SSM
  violation time, max PFL speed ratio, task error RMS, intent effort, joint travel and the return (the env's reward
  summed over the episode, ``episode_return``), each with a bootstrap 95 % CI (BCa, percentile where BCa is
  undefined; a constant sample gives ``[c, c]``). Then an ``oracle`` row per
  scenario and group: the episodes `none` collides in that no null-space path avoids, over the labelled ones.
* **Oracle labels.** ``episodes.csv``'s ``avoidable`` is the label of ``avnsi-gym bound`` for the episode (same
  scenario, split, env and seed), read from the bound's cache (``bound_cache``; empty when not cached;
  ``bound=True`` computes the missing labels first). The labels are the full episode's, also with ``max_steps``.
* ``collision_rate.png``, ``min_clearance.png``, ``task_error.png`` (with the shield axis also
  ``shield_comparison.png``); ``evaluation.json`` (the run's arguments, checked on resume). All of these are replaced
  atomically.

**Shields.** ``shields`` (modes of the env's ``safety_shield``: ``none``, ``ssm``, ``pfl``, ``ssm+pfl``) adds the shield
as an axis: every operator runs every episode under each shield, with the same seeds; episodes.csv and summary.csv
get a ``shield`` column after ``operator``; the summary adds ``SHIELD_METRICS`` (intervention and protective-stop
time, the convergence rate, the time to first convergence, the time a person is near and the task error's RMS
then); the oracle rows stay one per scenario (shield empty: the labels do not depend on a shield). Without
``shields`` (None) the grid has no such axis, the env no shield, and every file its columns of before. A folder
made with one cannot be resumed with the other.

**Scenarios.** An entry of ``scenarios`` is a shipped scenario name (run with its own default split),
``split:train`` / ``split:heldout`` (every *randomised* shipped scenario -- one with ``clutter``, a ``sweep``, a
``coworker`` or a start-pose range -- whose ``in_splits`` is not false, run with that ``scenario_split``; fixed
scenarios such as ``paper_task1_coworker`` have no held-out variant and are not part of a split group: name them
directly), ``name@split`` (a shipped randomised scenario at that split, e.g. ``moving_human@heldout``: the same cell
a split group would hold), or a path to a scenario YAML file (its text in the ``scenario`` column; it runs with its
own default split; a changed file is refused on resume). Fixed scenarios get ``split = "fixed"``. A group also gets
a summary row ``scenario = "split:heldout"`` pooling its scenarios' episodes.

**Env per scenario.** A scenario whose ``tasks`` list names only ``circle`` runs in
``avnsi_gym/NullSpaceTrack-v0``; every other scenario in ``env_id``.

**Seeds.** Episode ``i`` of scenario ``s`` is reset with the seed drawn from
``numpy.random.SeedSequence([seed, zlib.crc32(s), i])``, ``s`` what the scenario is: a shipped scenario's name, or
``sha256:<hex>`` of a scenario file's content (so ``copy.yaml``, ``./copy.yaml`` and its absolute path meet the same
episodes, on every machine); the operator gets the same seed: every operator meets the same layouts and cameras,
and the same ``seed`` gives the same table.

**Resume.** A rerun with the same ``out_dir`` skips the episodes already in ``episodes.csv`` (key:
operator, shield, scenario, split, episode, seed) and never duplicates a row; a partial last line (a process
killed mid-write) is dropped. ``env_id``, ``seed``, ``sim_mode``, ``max_steps``, the keyword arguments
of an operator already run and the content of a scenario file already run must be the same as in
``evaluation.json`` (else ``ValueError``); operators, scenarios and episodes may be added (the summary
covers exactly the grid of the current call; fewer episodes summarise the first ones). Two evaluations
cannot write into one folder at once (lock file ``.evaluation.lock``).

**Backends.** ``local``: ``workers`` processes (``spawn`` context; ``workers=1`` runs in this
process). ``ray`` (``pip install "avnsi-gym[ray]"``): one Ray task per episode, on the cluster at
``address`` (``ray.init(address=...)``; avnsi-gym must be installed on its nodes) or on a local Ray
instance with ``workers`` CPUs; an already initialised Ray connection is used as it is. The rows are
the same as with ``local``.

The parts: ``grid`` (scenario entries, operator checks, ``Unit``, ``Job``, ``episode_seed``, ``run_job``), ``log``
(file names, ``EpisodeLog``: ``episodes.csv`` and resume, ``read_episodes``, the lock), ``arguments`` (``Settings``,
``evaluation.json``), ``summary`` (typed ``SummaryRow``, summary.csv, .md), ``figures``, ``runner`` (run_evaluation).
"""

from avnsi_gym.experiments.evaluate.grid import (
    DEFAULT_ENV_ID,
    SPLIT_PREFIX,
    TRACK_ENV_ID,
    Unit,
    episode_seed,
    resolve_scenarios,
)
from avnsi_gym.experiments.evaluate.log import FILES, read_episodes
from avnsi_gym.experiments.evaluate.runner import run_evaluation
from avnsi_gym.experiments.evaluate.summary import (
    METRICS,
    ORACLE,
    SHIELD_METRICS,
    MetricSummary,
    SummaryRow,
    format_table,
)
from avnsi_gym.experiments.executor import BACKENDS, MissingDependencyError
from avnsi_gym.experiments.stats import bootstrap_ci, wilson_ci
from avnsi_gym.operators.base import parse_operator_args

__all__ = [
    "BACKENDS",
    "DEFAULT_ENV_ID",
    "FILES",
    "METRICS",
    "ORACLE",
    "SHIELD_METRICS",
    "SPLIT_PREFIX",
    "TRACK_ENV_ID",
    "MetricSummary",
    "MissingDependencyError",
    "SummaryRow",
    "Unit",
    "bootstrap_ci",
    "episode_seed",
    "format_table",
    "parse_operator_args",
    "read_episodes",
    "resolve_scenarios",
    "run_evaluation",
    "wilson_ci",
]
