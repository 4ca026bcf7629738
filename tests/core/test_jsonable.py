"""Strict-JSON cleaning (acrov_core.jsonable): NaN/inf -> null, numpy -> Python."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest

from acrov_core.jsonable import finite_or_none, jsonable

NAN, INF = float("nan"), float("inf")


def _former_finite_json(obj: Any) -> Any:
    """The cleaner the CLI used before (kept here to pin its output)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _former_finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_former_finite_json(v) for v in obj]
    return obj


def test_non_finite_floats_become_none_at_any_depth():
    data = {"a": NAN, "b": [1.0, INF, (-INF, 2)], "c": {"d": {"e": NAN}}, "f": "nan", "g": None, "h": True}
    assert jsonable(data) == {"a": None, "b": [1.0, None, [None, 2]], "c": {"d": {"e": None}}, "f": "nan",
                              "g": None, "h": True}


def test_numpy_scalars_and_arrays_become_python_values():
    data = {"f64": np.float64(0.1), "f32": np.float32(0.5), "i": np.int64(3), "b": np.bool_(True),
            "nan": np.float32("nan"), "arr": np.array([1.0, np.nan]), "m": np.arange(4).reshape(2, 2)}
    out = jsonable(data)
    assert out == {"f64": 0.1, "f32": 0.5, "i": 3, "b": True, "nan": None, "arr": [1.0, None], "m": [[0, 1], [2, 3]]}
    assert [type(out[k]) for k in ("f64", "f32", "i", "b")] == [float, float, int, bool]
    json.dumps(out, allow_nan=False)


@pytest.mark.parametrize("data", [
    {"metrics": {"settling_time_s": None, "rmse": 0.012345678901234, "x": NAN}, "impacts": [{"t": 30.0}]},
    [1, 2.5, -0.0, 1e-300, 1e300, INF, "s", None, False, np.float64(1 / 3), np.float64(NAN)],
    {"nested": [[[NAN]]], "keys": {1: 2.0, "k": (1.0, 2.0)}},
])
def test_output_is_byte_identical_to_the_former_cleaner(data):
    assert json.dumps(jsonable(data), allow_nan=False) == json.dumps(_former_finite_json(data), allow_nan=False)


@pytest.mark.parametrize(("value", "expected"), [
    (1.5, 1.5), (np.float64(2.0), 2.0), (3, 3.0), (None, None), (NAN, None), (-INF, None), (np.float32("inf"), None),
])
def test_finite_or_none(value, expected):
    out = finite_or_none(value)
    assert out == expected and (out is None or type(out) is float)
