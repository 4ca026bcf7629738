"""Depth and pitch trajectories: the one schema, its interpolation and its feasibility."""

from .feasibility import *  # noqa: F401,F403
from .feasibility import __all__  # noqa: F401
