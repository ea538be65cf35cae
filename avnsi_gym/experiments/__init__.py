"""Experiments over the env: one rollout loop, the parallel executor, statistics, atomic output, figures; and the
jobs built on them (evaluate, reproduce, bench, train, demo, run)."""
