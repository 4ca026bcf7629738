"""Experiments as data and their drivers: scenarios, plant files, the runner, comparisons, metrics, figures, the thesis' tables."""
