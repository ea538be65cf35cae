"""The names of what an evaluation writes into its folder."""

from __future__ import annotations

DEFAULT_OUT_DIR = "evaluation_out"
FILES = {
    "episodes": "episodes.csv",
    "summary_csv": "summary.csv",
    "summary_md": "summary.md",
    "arguments": "evaluation.json",
    "collision_rate_figure": "collision_rate.png",
    "min_clearance_figure": "min_clearance.png",
    "task_error_figure": "task_error.png",
}
#: held for the whole run: two evaluations cannot write into one folder at once
LOCK_FILE = ".evaluation.lock"
