"""The user-facing top: the gapbench CLI, trials, scoring, reports and the virtual bench."""
