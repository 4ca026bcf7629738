"""Values made fit for strict JSON (``json.dumps(..., allow_nan=False)``).

JSON has no NaN or infinity: a metric that does not exist (a run that never settles) or an
estimate not yet initialised is written as ``null``. numpy scalars, which ``json`` refuses
(except float64, a ``float``), become the Python numbers they hold.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["jsonable", "finite_or_none"]


def finite_or_none(value: float | np.floating[Any] | None) -> float | None:
    """``value`` as a Python float, or None when it is None, NaN or infinite.

    Parameters
    ----------
    value : float, numpy floating or None
        One number.

    Returns
    -------
    float or None
    """
    return float(value) if value is not None and math.isfinite(value) else None


def jsonable(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None and numpy values by Python ones.

    Parameters
    ----------
    obj : Any
        Nested dicts, lists and tuples of numbers, strings, booleans, None, numpy scalars and
        arrays. Dict keys are kept as they are.

    Returns
    -------
    Any
        The same structure (tuples and arrays as lists), ready for ``json.dumps`` with
        ``allow_nan=False``; values of other types are returned unchanged.
    """
    # Checked in order of frequency: this runs on every telemetry frame that holds a NaN.
    if isinstance(obj, float):  # numpy's float64 too: float() makes it a Python float
        return float(obj) if math.isfinite(obj) else None
    if obj is None or isinstance(obj, (str, int)):  # bool is an int
        return obj
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return jsonable(obj.item())
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    return obj
