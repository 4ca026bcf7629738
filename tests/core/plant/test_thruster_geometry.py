"""Thrusters as data (``[[thrusters.units]]``) and the allocation from the geometry (issue 30)."""

from __future__ import annotations

from collections.abc import Sequence

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from acrov_core.plant.allocation import GeometryAllocator
from acrov_core.cli import main
from acrov_core.experiments.plant_files import PlantSpec, load_plant
from acrov_core.plant.thruster_geometry import WRENCH_AXES, acrov_layout, equivalent_pair, geometry_matrix
from acrov_core.plant.thrusters import DEFAULT_SATURATION_ORDER, SaturationPriority, ThrusterParams, allocate

_UNIT = ('[[thrusters.units]]\nposition_m = [{x}, {y}, {z}]\naxis = [{a}, {b}, {c}]\n'
         'limit_forward_n = {fwd}\nlimit_reverse_n = {rev}\n')


def _units(rows: Sequence[tuple[float, ...]]) -> str:
    """Plant-file text of units (x, y, z, a, b, c, fwd, rev); gains of the right length."""
    n = len(rows)
    head = (f"[thrusters]\nforward_gain = {[1.0] * n}\nreverse_gain = {[1.0] * n}\n"
            f"propeller_model = {['lag'] * n}\n").replace("'", '"')
    return head + "".join(_UNIT.format(x=x, y=y, z=z, a=a, b=b, c=c, fwd=f, rev=r) for x, y, z, a, b, c, f, r in rows)


_GOOD = [(0.1, 0.0, 0.0, 0.0, 0.0, 1.0, 10.0, -10.0), (-0.1, 0.0, 0.0, 0.0, 0.0, 1.0, 10.0, -10.0),
         (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 10.0, -10.0)]


@pytest.mark.parametrize(("rows", "extra", "pattern"), [
    ([(0.1, 0, 0, 0, 0, 0, 10, -10), *_GOOD[1:]], "", r"thrusters.units.0: axis: a thruster axis of zero length"),
    ([(0.1, 0, 0, 0, 0, 0.5, 10, -10), *_GOOD[1:]], "", r"axis: must be a unit vector"),
    ([(0.1, 0, 0, 1, 0, 0, 10, -10), (-0.1, 0, 0, 1, 0, 0, 10, -10)], "", r"cannot produce heave"),
    ([(0.0, 0, 0, 0, 0, 1, 10, -10), (0.0, 0, 0, 1, 0, 0, 10, -10)], "", r"cannot produce a pitch moment"),
    ([(0.1, 0, 0, 0, 0, 1, 10, 10), *_GOOD[1:]], "", r"thrusters.units.0.limit_reverse_n: Input should be less than 0"),
    ([(0.1, 0, 0, 0, 0, 1, -10, -10), *_GOOD[1:]], "", r"thrusters.units.0.limit_forward_n: Input should be greater"),
    (_GOOD, "curve = { input = [-1.0, 0.0, 0.5, 1.0], force_n = [-5.0, 0.0, 6.0, 4.0] }\n",
     r"force_n: the curve is not monotonic"),
    (_GOOD, "curve = { polynomial = [0.0, 8.9, 0.0, 176.0, 0.0, -404.1, 0.0, 389.9, 0.0, -140.3] }\n",
     r"polynomial: the curve is not monotonic"),
])
def test_bad_thruster_units_exit_2_with_one_line_naming_the_key(tmp_path: Path, capsys, rows, extra, pattern):
    bad = tmp_path / "bad.toml"
    bad.write_text(_units(rows) + extra)
    assert main(["run", "nominal", "--plant", str(bad), "--duration", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(bad) in err
    assert re.search(pattern, err), err


def test_gains_must_have_one_value_per_unit(tmp_path: Path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(_units(_GOOD).replace("forward_gain = [1.0, 1.0, 1.0]", "forward_gain = [1.0, 1.0]"))
    assert main(["run", "nominal", "--plant", str(bad), "--duration", "1", "--out", str(tmp_path)]) == 2
    assert "forward_gain: one value per thruster, 3 (got 2)" in capsys.readouterr().err


def test_the_acrov_units_are_recognised_as_todays_legacy_fields():
    for name in ("appendix-e", "pool", "pool-estimates"):
        t = load_plant(name).thrusters
        assert t.units is None and (t.l1_m, t.l2_m, t.limit_n) == (0.06, 0.06, 1.1)
        assert acrov_layout(t.geometry_units) is not None
    assert load_plant("appendix-e").thrusters == ThrusterParams()
    # Written back, they are units again, and read back the same plant.
    spec = load_plant("pool")
    text = spec.to_toml()
    assert text.count("[[thrusters.units]]") == 6 and "\nl1_m" not in text
    import tomllib
    assert PlantSpec.model_validate(tomllib.loads(text)) == spec


def test_a_scenario_may_not_contradict_the_units(tmp_path: Path):
    from acrov_core.errors import UserError
    from acrov_core.experiments.scenarios import load_scenario

    (tmp_path / "s.toml").write_text('plant = "bluerov2-heavy"\n[thrusters]\nlimit_n = 2.0\n')
    with pytest.raises(UserError, match=r"limit_n: 2 contradicts \[\[thrusters.units\]\]"):
        load_scenario(tmp_path / "s.toml")


def test_bluerov2_geometry_has_ardusubs_vectored_6dof_factor_signs():
    """AP_Motors6DOF.cpp, SUB_FRAME_VECTORED_6DOF: (roll, pitch, yaw, throttle, forward, lateral) per motor.

    ArduSub's throttle is positive up and our heave positive down; its roll, pitch, yaw, forward
    and lateral have our signs (right, nose up, clockwise seen from above, forward, starboard).
    """
    ardusub = [(0, 0, 1, 0, -1, 1), (0, 0, -1, 0, -1, -1), (0, 0, -1, 0, 1, 1), (0, 0, 1, 0, 1, -1),
               (1, -1, 0, -1, 0, 0), (-1, -1, 0, -1, 0, 0), (1, 1, 0, -1, 0, 0), (-1, 1, 0, -1, 0, 0)]
    b = geometry_matrix(load_plant("bluerov2-heavy").thrusters.units or ())
    ours = [(np.sign(b[3, i]), np.sign(b[4, i]), np.sign(b[5, i]), -np.sign(b[2, i]), np.sign(b[0, i]),
             np.sign(b[1, i])) for i in range(8)]
    # A horizontal thruster 9.5 cm below the CB also rolls and pitches the vehicle: ArduSub's 0 there is its
    # mixer's choice, not the physics; compare the factors ArduSub gives as non-zero.
    for motor, (a, o) in enumerate(zip(ardusub, ours), start=1):
        for axis, x, y in zip(("roll", "pitch", "yaw", "throttle", "forward", "lateral"), a, o):
            if x != 0:
                assert x == y, (motor, axis)


def test_bluerov2_equivalent_pair_is_two_t200_reverse_limits_per_end():
    t = load_plant("bluerov2-heavy").thrusters
    pair = equivalent_pair(t.units or ())
    assert pair.l1_m == pytest.approx(0.12) and pair.limit_n == pytest.approx(2 * 39.913)
    assert t.limit_n == 51.485 and t.count == 8


def _room(b: np.ndarray, axis: int, other: int, value: float, low: np.ndarray, high: np.ndarray) -> float:
    """The full geometry's largest |wrench| on ``axis`` both ways (the smaller) with ``other`` at ``value``, the
    rest of the actuated axes at 0 (linear programmes over the eight thrusts)."""
    rows = [i for i in range(6) if i != axis and np.any(np.abs(b[i]) > 1e-12)]
    tau = np.zeros(6)
    tau[other] = value
    out = []
    for sign in (1.0, -1.0):
        res = linprog(-sign * b[axis], A_eq=b[rows], b_eq=tau[rows], bounds=list(zip(low, high)), method="highs")
        out.append(-float(res.fun) if res.status == 0 else 0.0)
    return max(0.0, min(out))


def test_bluerov2_equivalent_pair_never_promises_more_than_the_full_geometry():
    """What the controllers, the feasibility and the envelope read of the pair (heave room for a pitch moment,
    pitch room for a heave force) is at most the eight-thruster geometry's in the weaker direction, and equal on
    the axes alone: conservative, never more than the thrusters give. With the heave held, the T200's larger
    forward thrust leaves the full geometry a little more pitch room (19.28 against 19.04 N m at 1 N)."""
    t = load_plant("bluerov2-heavy").thrusters
    pair = t.vertical_pair()
    b = geometry_matrix(t.units or ())
    low, high = np.array([u.reverse_n for u in t.units or ()]), np.array([u.forward_n for u in t.units or ()])
    for moment in (0.0, 3.0, -9.0, 15.0, 19.0):
        assert pair.heave_room_n(moment) <= _room(b, 2, 4, moment, low, high) + 1e-6
    for force in (0.0, 1.0, -50.0, 120.0, 159.0):
        assert pair.pitch_room_nm(force) <= _room(b, 4, 2, force, low, high) + 1e-6
    assert _room(b, 2, 4, 0.0, low, high) == pytest.approx(pair.reach.heave_n, abs=1e-6)
    assert _room(b, 4, 2, 0.0, low, high) == pytest.approx(pair.reach.pitch_nm, abs=1e-6)
    assert _room(b, 4, 2, 1.0, low, high) == pytest.approx(19.27824, abs=1e-5)  # the room the pair leaves unused


# --- the allocation's properties, for both vehicles ---------------------------------------------------------
def _feasible(b: np.ndarray, rows: list[int], tau: np.ndarray, low: np.ndarray, high: np.ndarray) -> bool:
    res = linprog(np.zeros(b.shape[1]), A_eq=b[rows], b_eq=tau[rows], bounds=list(zip(low, high)), method="highs")
    return res.status == 0


def _best_fraction(b, rows_fixed, target, k, asked, later, low, high) -> float:
    """The largest fraction of axis k with the axes before it at their targets, the later ones in [0, asked]."""
    n = b.shape[1]
    a_eq = np.zeros((len(rows_fixed) + 1, n + 1))
    a_eq[:-1, :n] = b[rows_fixed]
    a_eq[-1, :n], a_eq[-1, n] = b[k], -asked[k]
    ub, bu = [], []
    for j in later:
        s = 1.0 if asked[j] > 0 else -1.0
        if abs(asked[j]) <= 1e-12:
            ub += [np.append(b[j], 0.0), np.append(-b[j], 0.0)]
            bu += [1e-9, 1e-9]
        else:
            ub += [np.append(s * b[j], 0.0), np.append(-s * b[j], 0.0)]
            bu += [abs(asked[j]), 0.0]
    cost = np.zeros(n + 1)
    cost[-1] = -1.0
    res = linprog(cost, A_ub=np.array(ub) if ub else None, b_ub=np.array(bu) if bu else None, A_eq=a_eq,
                  b_eq=np.append(target[rows_fixed], 0.0), bounds=[*zip(low, high), (0.0, 1.0)], method="highs")
    return float(res.x[-1]) if res.status == 0 else 0.0


_WRENCH = st.tuples(*[st.floats(-1.0, 1.0)] * 6)
_SCALES = {"bluerov2-heavy": (120.0, 120.0, 250.0, 0.0, 25.0, 30.0), "appendix-e": (2.0, 2.0, 3.0, 0.0, 0.2, 0.2)}


@pytest.mark.parametrize("plant", ["bluerov2-heavy", "appendix-e"])
@settings(max_examples=50, deadline=None, derandomize=True)
@given(raw=_WRENCH, order=st.permutations(DEFAULT_SATURATION_ORDER), size=st.sampled_from([0.5, 1.0]))
def test_allocation_respects_limits_is_exact_when_feasible_and_honours_the_order(plant, raw, order, size):
    """Half-size wrenches are mostly feasible, many with the pseudo-inverse beyond a limit (the null space
    must be used); full-size ones mostly infeasible (the priority order decides)."""
    units = load_plant(plant).thrusters.geometry_units
    alloc = GeometryAllocator(units, tuple(order))
    b, low, high = alloc.matrix, alloc.low, alloc.high
    asked = np.array(raw) * np.array(_SCALES[plant]) * size
    out = alloc.allocate(asked)
    assert np.all(out.thrust_n >= low - 1e-9) and np.all(out.thrust_n <= high + 1e-9)
    rows = list(alloc.actuated)
    tol = 1e-6 * max(1.0, float(np.max(np.abs(asked))))
    if _feasible(b, rows, asked, low, high):
        np.testing.assert_allclose(out.applied[rows], asked[rows], atol=tol)
        return
    # Not feasible: each axis gets a fraction in [0, 1] of what it asked (never the wrong sign), the
    # first axis cut gets the most it can with the ones before it served, and those are served fully.
    achieved = out.applied
    for k in rows:
        if abs(asked[k]) > 1e-9:
            assert -1e-6 <= achieved[k] / asked[k] <= 1.0 + 1e-6, (WRENCH_AXES[k], achieved[k], asked[k])
        else:
            assert abs(achieved[k]) <= tol
    seq = list(alloc.order)
    cut = next(i for i, k in enumerate(seq) if abs(achieved[k] - asked[k]) > tol)
    k = seq[cut]
    best = _best_fraction(b, seq[:cut], asked, k, asked, seq[cut + 1:], low, high)
    assert achieved[k] / asked[k] == pytest.approx(best, abs=1e-6)


@settings(max_examples=80, deadline=None, derandomize=True)
@given(tau_z=st.floats(-4.0, 4.0), tau_theta=st.floats(-0.3, 0.3))
def test_acrov_closed_form_is_the_exact_depth_first_solution(tau_z, tau_theta):
    """Eq. 7.4's depth-first fit (today's arithmetic) equals the general allocator on the AC-ROV's units."""
    params = ThrusterParams(priority=SaturationPriority.depth)
    legacy = allocate(tau_z, tau_theta, 0.0, 0.0, 0.0, params)
    general = GeometryAllocator(params.geometry_units, ("heave", "pitch", "roll", "yaw", "surge", "sway"))
    out = general.allocate(np.array([0.0, 0.0, tau_z, 0.0, tau_theta, 0.0]))
    np.testing.assert_allclose(legacy.thrust_n, out.thrust_n, atol=1e-7)


def test_bluerov2_allocation_of_a_pure_heave_uses_the_four_verticals_equally():
    t = load_plant("bluerov2-heavy").thrusters
    a = allocate(40.0, 0.0, 0.0, 0.0, 0.0, t)
    np.testing.assert_allclose(a.thrust_n[4:], [10.0] * 4, atol=1e-9)
    np.testing.assert_allclose(a.thrust_n[:4], 0.0, atol=1e-9)
    assert a.applied == pytest.approx((40.0, 0.0))
    # Beyond the reach, depth first: the heave force is cut to the four reverse limits, the pitch to 0.
    up = allocate(-400.0, 5.0, 0.0, 0.0, 0.0, t)
    assert up.applied is not None and up.applied[0] == pytest.approx(-4 * 39.913, rel=1e-6)
    assert abs(up.applied[1]) <= 1e-6 and math.isclose(float(np.min(up.thrust_n)), -39.913, rel_tol=1e-9)
