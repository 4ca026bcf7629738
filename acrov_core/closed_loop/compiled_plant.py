"""The plant's inner loop compiled with numba: :meth:`Plant.advance <acrov_core.closed_loop.simulation.Plant.advance>`, same arithmetic.

One control period of the plant is ten RK4 steps at 100 Hz, each with four evaluations of
:func:`~acrov_core.plant.vehicle.state_derivative`, the thrusters' first-order response, the
propellers' immersion and the events; in pure Python that was two thirds of a 180 s PID
flight (``docs/simulator.md``, the profile). This module runs that loop as one compiled
call per control period. The reference stays the pure-Python path of
:mod:`acrov_core.closed_loop.simulation` and :mod:`acrov_core.plant.vehicle`: the kernel repeats its operations
in the same order, without fast-math (no reassociation, no fused multiply-add), so a run
gives the same floats (``tests/core/closed_loop/test_compiled_plant.py`` checks whole runs bit for bit
and ``acrov compare --json`` for every controller on both plants).

What the kernel covers (:func:`supports`): every plant of the plant files except the thrusters
on Yoerger's shaft model (eq. 3.14), whose closed-form branches stay in Python; a plant with
one of those steps on the reference path.

The kernels are compiled with explicit signatures when this module is imported (numba's
``cache=True`` keeps the machine code in ``__pycache__``, so only the first import on a
machine compiles): a first control period never waits for a compiler.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Protocol

import numpy as np
from numba import njit

from acrov_core.numba_cache import install as install_shared_cache
from acrov_core.plant.environment import EventSchedule
from acrov_core.plant.thrusters import Allocation, DeadZoneMode, SaturationPriority, ThrusterBank, ThrusterParams
from acrov_core.plant.vehicle import DynamicsConstants
from acrov_core.plant.vertical_pair import VerticalPair
from acrov_core.signals import Wrench

# Imported at the top, not inside CompiledPlant.drive: an import statement there cost some 9 us a
# control period. The simulation imports this module only when a plant asks for the compiled engine.
from .plant_outputs import Drive, TrueState

install_shared_cache()  # before the first njit: cached by the sources' content (acrov_core/numba_cache.py)

__all__ = ["Plant", "PARAM_SIZE", "IMPACT_SIZE", "WORK_SIZE", "IO_SIZE", "pack_params", "pack_impacts", "supports",
           "advance_kernel", "period_kernel", "derivative_kernel", "truth_into", "CompiledPlant"]

class _Config(Protocol):
    @property
    def thrusters(self) -> ThrusterParams: ...
    @property
    def plant_dt_s(self) -> float: ...


class Plant(Protocol):
    """What the compiled engine reads and writes of a plant (:class:`acrov_core.closed_loop.simulation.Plant`).

    A protocol, so that this module imports nothing of the simulation (no import cycle): the
    simulation's ``Plant`` has every member, and the glue moves its state in and out around a call.
    """

    state: list[float]
    immersion: list[float]
    thrust_n: list[float]
    t_s: float
    _steps: int
    _history: deque[tuple[float, ...]]

    @property
    def config(self) -> _Config: ...
    @property
    def constants(self) -> DynamicsConstants: ...
    @property
    def events(self) -> EventSchedule: ...
    @property
    def thrusters(self) -> ThrusterBank: ...
    @property
    def vertical_pair(self) -> VerticalPair: ...


_C45 = math.cos(math.pi / 4)
_PITCH_GUARD = math.radians(89.0)  # kinematics.PITCH_GUARD_RAD (the same expression)

# Layout of the constants vector (float64): indices into it.
_MASS, _DAMP, _QUAD = 0, 6, 12
_WEIGHT, _RIGHTING, _HULL_H, _POOL, _STIFF, _BDAMP = 18, 19, 20, 21, 22, 23
_CURRENT = 24
_FLAG_QUAD, _FLAG_ADDED, _FLAG_CORIOLIS = 27, 28, 29
_H_MOUNT, _V_MOUNT, _L1, _L2, _PROP_D, _TC = 30, 31, 32, 33, 34, 35
# The allocation (thrusters.allocate) and the thrusters' characteristic (ThrusterBank.command).
_LIMIT, _PAIR_LIMIT, _DEPTH_FIRST = 36, 37, 38
_HYSTERESIS, _DEAD_ZONE, _SHIFT, _ASYMMETRIC, _FORWARD, _REVERSE = 39, 40, 41, 42, 43, 49
#: Constants in the vector :func:`pack_params` builds; 4 work slots follow them (the force at
#: the origin, then the buoyancy, written by :func:`advance_kernel` at each step).
PARAM_SIZE = 55
_WORK = 4
#: Columns of one impact row: t, duration, force, direction (3), has moment, lever arm (3).
IMPACT_SIZE = 10


def pack_params(plant: Plant) -> np.ndarray:
    """The plant's constants as the kernel's float vector (buoyancy apart: events change it).

    Parameters
    ----------
    plant : Plant
        Its ``constants`` (the vehicle and the pool) and ``config.thrusters`` (geometry, lag).

    Returns
    -------
    numpy.ndarray
        ``(PARAM_SIZE + 4,)`` float64, the work slots zero.
    """
    c = plant.constants
    t = plant.config.thrusters
    out = np.zeros(PARAM_SIZE + _WORK)
    out[_MASS:_MASS + 6] = c.mass
    out[_DAMP:_DAMP + 6] = c.damping
    out[_QUAD:_QUAD + 6] = c.quadratic_damping
    out[_WEIGHT], out[_RIGHTING], out[_HULL_H] = c.weight, c.righting_moment, c.hull_height
    out[_POOL], out[_STIFF], out[_BDAMP] = c.pool_depth, c.bottom_stiffness, c.bottom_damping
    out[_CURRENT:_CURRENT + 3] = c.current_earth
    out[_FLAG_QUAD], out[_FLAG_ADDED], out[_FLAG_CORIOLIS] = float(c.quadratic), float(c.added_mass), float(c.coriolis)
    out[_H_MOUNT], out[_V_MOUNT] = t.horizontal_mount_z_m, t.vertical_mount_z_m
    out[_L1], out[_L2], out[_PROP_D] = plant.vertical_pair.l1_m, t.l2_m, t.propeller_diameter_m
    out[_TC] = t.time_constant_s
    bank = plant.thrusters.params
    out[_LIMIT], out[_PAIR_LIMIT] = t.limit_n, plant.vertical_pair.limit_n
    out[_DEPTH_FIRST] = float(t.priority is SaturationPriority.depth)
    out[_HYSTERESIS], out[_DEAD_ZONE] = bank.hysteresis_n, bank.dead_zone_n
    out[_SHIFT] = float(bank.dead_zone_mode is DeadZoneMode.shift)
    out[_ASYMMETRIC] = float(any(g != 1.0 for g in (*bank.forward_gain, *bank.reverse_gain)))
    if t.units is None:  # a general geometry's gains are in its own array (compiled_geometry.pack_geometry)
        out[_FORWARD:_FORWARD + 6], out[_REVERSE:_REVERSE + 6] = bank.forward_gain, bank.reverse_gain
    return out


def pack_impacts(plant: Plant, t0_s: float, t1_s: float) -> np.ndarray:
    """The impacts that may act within ``[t0_s, t1_s]``, in the schedule's order, one row each.

    The kernel tests each row's window exactly as :meth:`EventSchedule.load
    <acrov_core.plant.environment.EventSchedule.load>` does; this only leaves out the rows that
    cannot act (and keeps the schedule's order, so the forces add up in the same order).
    """
    rows = []
    for imp in plant.events.impacts:
        if imp.t_s > t1_s:
            break
        if t0_s < imp.t_s + imp.duration_s:
            dx, dy, dz = imp.direction
            ax, ay, az = imp.lever_arm_m
            rows.append((imp.t_s, imp.duration_s, imp.force_n, dx, dy, dz, float(imp.has_moment), ax, ay, az))
    return np.array(rows, dtype=np.float64).reshape(-1, IMPACT_SIZE)


def supports(plant: Plant) -> bool:
    """Whether the compiled engine runs this plant: everything but Yoerger's propellers.

    A plant file's ``[[thrusters.units]]`` that are not the AC-ROV's six (``ThrusterParams.units``
    not None) run on :mod:`~acrov_core.closed_loop.compiled_geometry`'s kernels, the AC-ROV's on this module's.
    """
    return not plant.thrusters.propellers


@njit(cache=True, nogil=True)
def _clamp01(f: float) -> float:
    return 0.0 if f <= 0.0 else (1.0 if f >= 1.0 else f)


@njit("void(float64[::1], float64[::1], float64, float64, float64, float64, float64, float64,"
      " float64[:, ::1], int64, float64[::1])", cache=True, nogil=True)
def derivative_kernel(s: np.ndarray, p: np.ndarray, t1: float, t2: float, t3: float, t4: float, t5: float,
                      t6: float, loads: np.ndarray, n_loads: int, out: np.ndarray) -> None:
    """:func:`~acrov_core.plant.vehicle.state_derivative` into ``out`` (12,), operation for operation.

    ``s`` the state (12,); ``p`` :func:`pack_params`' vector whose work slots hold the earth-frame
    force at the origin [N] and the buoyancy [N]; ``t1..t6`` the body wrench [N, N m]; the first
    ``n_loads`` rows of ``loads`` the point loads, (earth force [N] 3, body lever arm [m] 3).
    """
    z, phi, theta, psi = s[2], s[3], s[4], s[5]
    u, v, w, pp, q, r = s[6], s[7], s[8], s[9], s[10], s[11]
    # kinematics.J_entries
    cphi, sphi = math.cos(phi), math.sin(phi)
    if not -_PITCH_GUARD <= theta <= _PITCH_GUARD:
        theta = max(-_PITCH_GUARD, min(_PITCH_GUARD, theta))
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    tth = sth / cth
    r11 = cpsi * cth
    r12 = -spsi * cphi + cpsi * sth * sphi
    r13 = spsi * sphi + cpsi * cphi * sth
    r21 = spsi * cth
    r22 = cpsi * cphi + sphi * sth * spsi
    r23 = -cpsi * sphi + sth * spsi * cphi
    r31 = -sth
    r32 = cth * sphi
    r33 = cth * cphi
    th12 = sphi * tth
    th13 = cphi * tth
    th22 = cphi
    th23 = -sphi
    th32 = sphi / cth
    th33 = cphi / cth
    fx, fy, fz = p[PARAM_SIZE], p[PARAM_SIZE + 1], p[PARAM_SIZE + 2]
    # hydrostatics.bottom_contact_force
    hull_h = p[_HULL_H]
    penetration = (z + 0.5 * hull_h) - p[_POOL]
    contact = 0.0
    if penetration > 0.0:
        push = p[_STIFF] * penetration + p[_BDAMP] * (r31 * u + r32 * v + r33 * w)
        contact = -push if push > 0.0 else 0.0
    fz += contact
    fbx = r11 * fx + r21 * fy + r31 * fz
    fby = r12 * fx + r22 * fy + r32 * fz
    fbz = r13 * fx + r23 * fy + r33 * fz
    cx, cy, cz = p[_CURRENT], p[_CURRENT + 1], p[_CURRENT + 2]
    ur = u - (r11 * cx + r21 * cy + r31 * cz)
    vr = v - (r12 * cx + r22 * cy + r32 * cz)
    wr = w - (r13 * cx + r23 * cy + r33 * cz)
    wmb = p[_WEIGHT] - p[PARAM_SIZE + 3] * _clamp01((z + 0.5 * hull_h) / hull_h)
    wzg = p[_RIGHTING]
    g1 = -wmb * r31
    g2 = -wmb * r32
    g3 = -wmb * r33
    g4 = wzg * r32
    g5 = -wzg * r31
    m1, m2, m3, m4, m5, m6 = p[0], p[1], p[2], p[3], p[4], p[5]
    d1, d2, d3, d4, d5, d6 = p[6], p[7], p[8], p[9], p[10], p[11]
    if p[_FLAG_QUAD] != 0.0:
        d1, d2, d3 = d1 + p[12] * abs(ur), d2 + p[13] * abs(vr), d3 + p[14] * abs(wr)
        d4, d5, d6 = d4 + p[15] * abs(pp), d5 + p[16] * abs(q), d6 + p[17] * abs(r)
    for i in range(n_loads):
        px, py, pz = loads[i, 0], loads[i, 1], loads[i, 2]
        ax, ay, az = loads[i, 3], loads[i, 4], loads[i, 5]
        bx = r11 * px + r21 * py + r31 * pz
        by = r12 * px + r22 * py + r32 * pz
        bz = r13 * px + r23 * py + r33 * pz
        t4 += ay * bz - az * by
        t5 += az * bx - ax * bz
        t6 += ax * by - ay * bx
    c1 = c2 = c3 = c4 = c5 = c6 = 0.0
    if p[_FLAG_CORIOLIS] != 0.0:  # vehicle._coriolis
        if p[_FLAG_ADDED] == 0.0:
            m = m1
            ix, iy, iz = m4, m5, m6
            c1, c2, c3 = m * (q * w - r * v), m * (r * u - pp * w), m * (pp * v - q * u)
            c4, c5, c6 = (iz - iy) * q * r, (ix - iz) * r * pp, (iy - ix) * pp * q
        else:
            c1, c2, c3 = m3 * w * q - m2 * v * r, m1 * u * r - m3 * w * pp, m2 * v * pp - m1 * u * q
            c4 = (m3 - m2) * v * w + (m6 - m5) * q * r
            c5 = (m1 - m3) * u * w + (m4 - m6) * r * pp
            c6 = (m2 - m1) * u * v + (m5 - m4) * pp * q
    out[0] = r11 * u + r12 * v + r13 * w
    out[1] = r21 * u + r22 * v + r23 * w
    out[2] = r31 * u + r32 * v + r33 * w
    out[3] = pp + th12 * q + th13 * r
    out[4] = th22 * q + th23 * r
    out[5] = th32 * q + th33 * r
    out[6] = (t1 + fbx - c1 - d1 * ur - g1) / m1
    out[7] = (t2 + fby - c2 - d2 * vr - g2) / m2
    out[8] = (t3 + fbz - c3 - d3 * wr - g3) / m3
    out[9] = (t4 - c4 - d4 * pp - g4) / m4
    out[10] = (t5 - c5 - d5 * q - g5) / m5
    out[11] = (t6 - c6 - d6 * r) / m6


@njit("void(float64[::1], float64[::1], float64, float64[::1])", cache=True, nogil=True)
def _immersion(s: np.ndarray, p: np.ndarray, d: float, out: np.ndarray) -> None:
    """Plant._propeller_immersion into ``out`` (6,)."""
    z, phi, theta = s[2], s[3], s[4]
    cth, sth, cphi = math.cos(theta), math.sin(theta), math.cos(phi)
    l1 = p[_L1]
    horizontal = _clamp01((z + cth * cphi * p[_H_MOUNT] + 0.5 * d) / d)
    front = _clamp01(((z - sth * l1 + cth * cphi * p[_V_MOUNT]) + 0.5 * d) / d)
    rear = _clamp01(((z + sth * l1 + cth * cphi * p[_V_MOUNT]) + 0.5 * d) / d)
    for i in range(4):
        out[i] = horizontal
    out[4] = front
    out[5] = rear


#: Layout of the kernel's work vector: the state (12), the thrusters' actual forces (6), their
#: targets after the characteristic (6), the propellers' immersion (6), the buoyancy B [N]
#: and the count of buoyancy changes applied.
WORK_STATE, WORK_FORCE, WORK_TARGET, WORK_IMMERSION, WORK_BUOYANCY, WORK_APPLIED = 0, 12, 18, 24, 30, 31
WORK_BACKLASH = 32  # the characteristic's memory (ThrusterBank._backlash), for period_kernel
WORK_SIZE = 38


@njit("float64(float64[::1], float64[::1], int64, float64, int64, float64[::1], float64[:, ::1], float64[:, ::1])",
      cache=True, nogil=True)
def advance_kernel(work: np.ndarray, p: np.ndarray, n: int, dt: float, steps0: int, buoy_events: np.ndarray,
                   impacts: np.ndarray, history: np.ndarray) -> float:
    """``n`` plant steps of :meth:`Plant.advance <acrov_core.closed_loop.simulation.Plant.advance>`, in place.

    Few arguments on purpose: numba's dispatcher checks the type of each one at every call,
    which costs more than the ten plant steps' arithmetic.

    Parameters
    ----------
    work : ndarray (WORK_SIZE,)
        The state, thrusters, immersion and buoyancy (see ``WORK_*``), updated in place.
    p : ndarray (PARAM_SIZE + 4,)
        :func:`pack_params`' vector (its work slots are overwritten).
    n, dt, steps0 : int, float, int
        Plant steps, their length [s] and the step counter at the start (t = steps dt).
    buoy_events : ndarray (2 k,)
        The schedule's pending buoyancy changes, (t_s, delta_n) flattened.
    impacts : ndarray (m, IMPACT_SIZE)
        :func:`pack_impacts`' rows.
    history : ndarray (n, 9)
        Receives :meth:`Plant._measurable` after each step.

    Returns
    -------
    float
        The simulated time at the end [s].
    """
    state = work[WORK_STATE:WORK_STATE + 12].copy()  # contiguous copies for the helpers' signatures
    force = work[WORK_FORCE:WORK_FORCE + 6].copy()
    target = work[WORK_TARGET:WORK_TARGET + 6].copy()
    immersion = work[WORK_IMMERSION:WORK_IMMERSION + 6].copy()
    n_buoy = buoy_events.shape[0] // 2
    tc = p[_TC]
    d = p[_PROP_D]
    h_hull = p[_HULL_H]
    m_imp = impacts.shape[0]
    loads = np.zeros((max(m_imp, 1), 6))
    mean = np.zeros(6)
    k1 = np.zeros(12)
    k2 = np.zeros(12)
    k3 = np.zeros(12)
    k4 = np.zeros(12)
    tmp = np.zeros(12)
    buoyancy = work[WORK_BUOYANCY]
    nxt = 0
    steps = steps0
    t = steps * dt
    for _ in range(n):
        # EventSchedule.buoyancy_due
        total = 0.0
        due = False
        while nxt < n_buoy and buoy_events[2 * nxt] <= t:
            total += buoy_events[2 * nxt + 1]
            nxt += 1
            due = True
        if due and total != 0.0:
            buoyancy += total
        # ThrusterBank.step (first-order lag)
        decay = 0.0 if tc <= 0.0 else math.exp(-dt / tc)
        mean_gain = 0.0 if tc <= 0.0 else tc / dt * (1.0 - decay)
        for i in range(6):
            gap = force[i] - target[i]
            mean[i] = target[i] + gap * mean_gain
            force[i] = target[i] + gap * decay
        _immersion(state, p, d, immersion)
        # Plant._body_wrench
        f1, f2, f3 = mean[0] * immersion[0], mean[1] * immersion[1], mean[2] * immersion[2]
        f4, f5, f6 = mean[3] * immersion[3], mean[4] * immersion[4], mean[5] * immersion[5]
        s = _C45
        t1 = s * (f1 - f2 - f3 + f4)
        t2 = s * (f1 + f2 + f3 + f4)
        t3 = f5 + f6
        t5 = p[_L1] * (f6 - f5)
        t6 = p[_L2] * s * (f1 - f2 + f3 - f4)
        # EventSchedule.load at mid-step
        tm = t + 0.5 * dt
        fx = fy = fz = 0.0
        n_loads = 0
        for j in range(m_imp):
            if impacts[j, 0] > tm:
                break
            if tm < impacts[j, 0] + impacts[j, 1]:
                f = impacts[j, 2]
                dx, dy, dz = impacts[j, 3], impacts[j, 4], impacts[j, 5]
                fx += f * dx
                fy += f * dy
                fz += f * dz
                if impacts[j, 6] != 0.0:
                    loads[n_loads, 0], loads[n_loads, 1], loads[n_loads, 2] = f * dx, f * dy, f * dz
                    loads[n_loads, 3], loads[n_loads, 4], loads[n_loads, 5] = impacts[j, 7], impacts[j, 8], impacts[j, 9]
                    n_loads += 1
        p[PARAM_SIZE], p[PARAM_SIZE + 1], p[PARAM_SIZE + 2], p[PARAM_SIZE + 3] = fx, fy, fz, buoyancy
        # simulation._rk4
        derivative_kernel(state, p, t1, t2, t3, 0.0, t5, t6, loads, n_loads, k1)
        for i in range(12):
            tmp[i] = state[i] + 0.5 * dt * k1[i]
        derivative_kernel(tmp, p, t1, t2, t3, 0.0, t5, t6, loads, n_loads, k2)
        for i in range(12):
            tmp[i] = state[i] + 0.5 * dt * k2[i]
        derivative_kernel(tmp, p, t1, t2, t3, 0.0, t5, t6, loads, n_loads, k3)
        for i in range(12):
            tmp[i] = state[i] + dt * k3[i]
        derivative_kernel(tmp, p, t1, t2, t3, 0.0, t5, t6, loads, n_loads, k4)
        hh = dt / 6.0
        for i in range(12):
            state[i] = state[i] + hh * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        steps += 1
        t = steps * dt
        # Plant._measurable (kinematics.euler_rates, hydrostatics.top_depth)
        phi, theta = state[3], state[4]
        cphi, sphi = math.cos(phi), math.sin(phi)
        if not -_PITCH_GUARD <= theta <= _PITCH_GUARD:
            theta = max(-_PITCH_GUARD, min(_PITCH_GUARD, theta))
        tth = math.tan(theta)
        pp, q, r = state[9], state[10], state[11]
        row = steps - steps0 - 1
        history[row, 0] = state[2] - 0.5 * h_hull
        history[row, 1] = state[3]
        history[row, 2] = state[4]
        history[row, 3] = state[5]
        history[row, 4] = pp + sphi * tth * q + cphi * tth * r
        history[row, 5] = cphi * q - sphi * r
        history[row, 6] = (sphi * q + cphi * r) / math.cos(theta)
        history[row, 7] = state[0]
        history[row, 8] = state[1]
    work[WORK_STATE:WORK_STATE + 12] = state
    work[WORK_FORCE:WORK_FORCE + 6] = force
    work[WORK_IMMERSION:WORK_IMMERSION + 6] = immersion
    work[WORK_BUOYANCY] = buoyancy
    work[WORK_APPLIED] = nxt
    return t


# period_kernel's in-out vector: the wrench and the pilot's horizontal inputs in, the
# allocation, the applied wrench, its cut axes and the true state's derived values out.
IO_WRENCH, IO_HORIZONTAL, IO_THRUST, IO_REQUESTED, IO_SATURATED = 0, 2, 5, 11, 17
IO_APPLIED, IO_CUT, IO_TRUTH = 23, 25, 27
IO_SIZE = 30
_SIN45 = math.sin(math.pi / 4)  # thrusters._S: one ulp from _C45, so kept apart


@njit(cache=True, nogil=True)
def _py_min(a: float, b: float) -> float:
    """Python's ``min(a, b)`` (the first unless the second is smaller: NaN included)."""
    return b if b < a else a


@njit(cache=True, nogil=True)
def _py_max(a: float, b: float) -> float:
    """Python's ``max(a, b)``."""
    return b if b > a else a


@njit(cache=True, nogil=True)
def _allocate(p: np.ndarray, io: np.ndarray) -> None:
    """:func:`~acrov_core.plant.thrusters.allocate` and the applied wrench of ``control_period``, into ``io``."""
    tau_z, tau_theta = io[IO_WRENCH], io[IO_WRENCH + 1]
    limit, l1 = p[_LIMIT], p[_L1]
    depth_first = p[_DEPTH_FIRST] != 0.0
    if depth_first:  # VerticalPair.fit_depth_first, no reserve
        pair_limit = p[_PAIR_LIMIT]
        common = 0.5 * tau_z
        reserve = 0.0  # allocate() asks for no pitch reserve
        kept = _py_min(abs(tau_theta), _py_max(0.0, reserve)) / (2.0 * l1)
        bound = _py_max(0.0, pair_limit - kept)
        c = _py_max(-bound, _py_min(bound, common))
        room = pair_limit - abs(c)
        diff = 0.5 * tau_theta / l1
        d = _py_max(-room, _py_min(room, diff))
        f5, f6 = c - d, c + d
    else:  # VerticalPair.split
        common = 0.5 * tau_z
        diff = 0.5 * tau_theta / l1
        f5, f6 = common - diff, common + diff
    a = io[IO_HORIZONTAL] / (4 * _C45)
    b = io[IO_HORIZONTAL + 1] / (4 * _SIN45)
    cy = io[IO_HORIZONTAL + 2] / (4 * p[_L2] * _SIN45)
    io[IO_REQUESTED], io[IO_REQUESTED + 1] = a + b + cy, -a + b - cy
    io[IO_REQUESTED + 2], io[IO_REQUESTED + 3] = -a + b + cy, a + b - cy
    io[IO_REQUESTED + 4], io[IO_REQUESTED + 5] = f5, f6
    low = -limit
    edge = limit * (1.0 - 1e-9)
    for i in range(6):
        r = io[IO_REQUESTED + i]
        if not math.isfinite(r):
            r = 0.0
            io[IO_REQUESTED + i] = r
        io[IO_THRUST + i] = low if r < low else (limit if r > limit else r)
        io[IO_SATURATED + i] = 1.0 if abs(r) >= edge else 0.0
    if depth_first:  # a thruster counts as saturated if the plain split would
        common = 0.5 * tau_z
        diff = 0.5 * tau_theta / l1
        if abs(common - diff) > limit * (1.0 + 1e-9):
            io[IO_SATURATED + 4] = 1.0
        if abs(common + diff) > limit * (1.0 + 1e-9):
            io[IO_SATURATED + 5] = 1.0
    g5, g6 = io[IO_THRUST + 4], io[IO_THRUST + 5]
    applied_z, applied_theta = g5 + g6, l1 * (g6 - g5)  # VerticalPair.combine
    io[IO_APPLIED], io[IO_APPLIED + 1] = applied_z, applied_theta
    io[IO_CUT] = 1.0 if abs(applied_z - tau_z) > 1e-9 else 0.0
    io[IO_CUT + 1] = 1.0 if abs(applied_theta - tau_theta) > 1e-9 else 0.0


@njit(cache=True, nogil=True)
def _characteristic(work: np.ndarray, p: np.ndarray, io: np.ndarray) -> None:
    """:meth:`ThrusterBank.command <acrov_core.plant.thrusters.ThrusterBank.command>` of the saturated thrusts."""
    half, d = 0.5 * p[_HYSTERESIS], p[_DEAD_ZONE]
    shift, asymmetric = p[_SHIFT] != 0.0, p[_ASYMMETRIC] != 0.0
    for i in range(6):
        c = io[IO_THRUST + i]
        pos = work[WORK_BACKLASH + i]
        if c > pos + half:
            pos = c - half
        elif c < pos - half:
            pos = c + half
        work[WORK_BACKLASH + i] = pos
        work[WORK_TARGET + i] = 0.0
        if abs(pos) < d:
            continue
        out = (pos - d if pos > 0.0 else pos + d) if shift else pos
        if asymmetric:
            out *= p[_FORWARD + i] if out > 0.0 else p[_REVERSE + i]
        work[WORK_TARGET + i] = out


@njit(cache=True, nogil=True)
def truth_into(work: np.ndarray, p: np.ndarray, io: np.ndarray, at: int) -> None:
    """:meth:`Plant.truth <acrov_core.closed_loop.simulation.Plant.truth>`'s depth and rates, into ``io[at:at + 3]``."""
    s = work
    phi, theta = s[3], s[4]
    if not -_PITCH_GUARD <= theta <= _PITCH_GUARD:
        theta = _py_max(-_PITCH_GUARD, _py_min(_PITCH_GUARD, theta))  # kinematics.guarded_pitch
    cphi, sphi, cth = math.cos(phi), math.sin(phi), math.cos(theta)
    r31, r32, r33, t22, t23 = -math.sin(theta), cth * sphi, cth * cphi, cphi, -sphi
    io[at] = s[2] - 0.5 * p[_HULL_H]
    io[at + 1] = r31 * s[6] + r32 * s[7] + r33 * s[8]
    io[at + 2] = t22 * s[10] + t23 * s[11]


@njit("float64(float64[::1], float64[::1], int64, float64, int64, float64[::1], float64[:, ::1], float64[:, ::1],"
      " float64[::1])", cache=True, nogil=True)
def period_kernel(work: np.ndarray, p: np.ndarray, n: int, dt: float, steps0: int, buoy_events: np.ndarray,
                  impacts: np.ndarray, history: np.ndarray, io: np.ndarray) -> float:
    """One control period of ``Simulation.step`` after the controller, in one call.

    The allocation of the wrench in ``io`` (:func:`~acrov_core.plant.thrusters.allocate`, with
    ``control_period``'s applied wrench and cut axes), the true state before the period
    (:meth:`Plant.truth <acrov_core.closed_loop.simulation.Plant.truth>`'s derived values), the thrusters'
    characteristic (:meth:`ThrusterBank.command <acrov_core.plant.thrusters.ThrusterBank.command>`)
    and :func:`advance_kernel`'s ``n`` steps; each the same operations as its Python original.

    Parameters
    ----------
    work, p, n, dt, steps0, buoy_events, impacts, history
        As :func:`advance_kernel`; ``work`` also holds the characteristic's memory at ``WORK_BACKLASH``.
    io : ndarray (IO_SIZE,)
        In: the wrench (``IO_WRENCH``: heave [N], pitch [N m]) and the horizontal inputs
        (``IO_HORIZONTAL``: surge [N], sway [N], yaw [N m]). Out: the thrusts, requested
        thrusts and saturation flags (1.0 / 0.0) per thruster, the applied wrench, whether each
        axis was cut, and the true depth [m], depth rate [m/s] and pitch rate [rad/s] before the period.

    Returns
    -------
    float
        The simulated time at the end [s].
    """
    _allocate(p, io)
    truth_into(work, p, io, IO_TRUTH)
    _characteristic(work, p, io)
    return advance_kernel(work, p, n, dt, steps0, buoy_events, impacts, history)


_NO_EVENTS = np.zeros(0)


class CompiledPlant:
    """The glue between a :class:`~acrov_core.closed_loop.simulation.Plant` and :func:`advance_kernel`.

    Holds the packed constants and the packed impacts (re-packed when the schedule's list
    changes), and moves the plant's Python state in and out around each call.
    """

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        self.params = pack_params(plant)
        #: Thrusters, and where the work vector's per-thruster blocks start (the WORK_* of six).
        self.count = n = plant.thrusters.count
        self._force, self._target, self._immersion = 12, 12 + n, 12 + 2 * n
        self._buoyancy, self._backlash = 12 + 3 * n, 14 + 3 * n
        self._impacts_key: tuple[int, ...] | None = None
        self._impacts = np.zeros((0, IMPACT_SIZE))
        self._history: dict[int, np.ndarray] = {}
        self._io = np.zeros(IO_SIZE)
        # The work vector of the last call and copies of the Python state it gave the plant:
        # the next call reuses the vector while the plant's values still equal those.
        self._work: np.ndarray | None = None
        self._given: tuple[list[float], list[float], list[float], list[float], list[float], float] | None = None

    def _packed_impacts(self) -> np.ndarray:
        impacts = self.plant.events.impacts
        key = tuple(map(id, impacts))
        if key != self._impacts_key:
            self._impacts = pack_impacts(self.plant, -math.inf, math.inf)
            self._impacts_key = key
        return self._impacts

    def advance(self, n: int, dt: float) -> None:
        """``n`` plant steps of ``dt`` [s] with the thrusters' targets already commanded."""
        work, pending, buoy, history = self._load(n)
        self.plant.t_s = advance_kernel(work, self.params, n, dt, self.plant._steps, buoy, self._packed_impacts(),
                                        history)
        self._store(work, n, pending, history)

    def drive(self, wrench: Wrench, horizontal: tuple[float, float, float], n: int) -> Drive:
        """:meth:`Plant.drive <acrov_core.closed_loop.simulation.Plant.drive>` over ``n`` plant steps, in one
        :func:`period_kernel` call."""
        pl = self.plant
        dt = pl.config.plant_dt_s
        state, t_s = pl.state, pl.t_s  # _store puts a new list in its place
        work, pending, buoy, history = self._load(n)
        io = self._io
        io[IO_WRENCH], io[IO_WRENCH + 1] = wrench.tau_z_n, wrench.tau_theta_nm
        io[IO_HORIZONTAL], io[IO_HORIZONTAL + 1], io[IO_HORIZONTAL + 2] = horizontal
        pl.t_s = period_kernel(work, self.params, n, dt, pl._steps, buoy, self._packed_impacts(), history, io)
        self._store(work, n, pending, history, characteristic=True)
        pl.thrust_n = list(pl.thrusters.force_n)
        out = io.tolist()
        kept = io.copy()  # the allocation's arrays are views of one copy
        alloc = Allocation(thrust_n=kept[IO_THRUST:IO_THRUST + 6], requested_n=kept[IO_REQUESTED:IO_REQUESTED + 6],
                           saturated=kept[IO_SATURATED:IO_SATURATED + 6].astype(bool))  # the kernel writes 1.0 / 0.0
        truth = TrueState(t_s=t_s, eta=tuple(state[:6]), nu=tuple(state[6:]), depth_m=out[IO_TRUTH],
                          depth_rate_mps=out[IO_TRUTH + 1], pitch_rate_radps=out[IO_TRUTH + 2])
        return Drive(allocation=alloc, applied=Wrench(out[IO_APPLIED], out[IO_APPLIED + 1]),
                     saturated=(out[IO_CUT] != 0.0, out[IO_CUT + 1] != 0.0), truth=truth)

    def _load(self, n: int) -> tuple[np.ndarray, list[tuple[float, float]], np.ndarray, np.ndarray]:
        """The plant's Python state as the kernels' work vector, its pending buoyancy changes, the history rows.

        The last call's vector is reused while the plant's state, thruster forces, targets and
        backlash, immersion and buoyancy still equal what :meth:`_store` gave it (no one set them
        since: building the vector anew cost a tenth of a PID period). Equal is ``==``: a zero
        written over a zero of the other sign is not seen.
        """
        pl = self.plant
        bank = pl.thrusters
        work, given = self._work, self._given
        if work is not None and given is not None and pl.state == given[0] and bank.force_n == given[1] \
                and bank.target_n == given[2] and pl.immersion == given[3] and bank.backlash_n == given[4] \
                and pl.constants.buoyancy == given[5]:
            work[self._buoyancy + 1] = 0.0  # WORK_APPLIED
        else:
            work = np.array([*pl.state, *bank.force_n, *bank.target_n, *pl.immersion, pl.constants.buoyancy, 0.0,
                             *bank.backlash_n])
        pending = pl.events.pending_buoyancy()
        buoy = np.array(pending, dtype=np.float64).reshape(-1) if pending else _NO_EVENTS
        history = self._history.get(n)
        if history is None:
            history = self._history[n] = np.empty((n, 9))
        return work, pending, buoy, history

    def _store(self, work: np.ndarray, n: int, pending: list[tuple[float, float]], history: np.ndarray, *,
               characteristic: bool = False) -> None:
        """The work vector and the history rows back into the plant's Python state.

        ``characteristic``: the call also ran the thrusters' characteristic (:func:`period_kernel`),
        so their targets and backlash come back too.
        """
        pl = self.plant
        bank = pl.thrusters
        pl._steps += n
        out = work.tolist()
        force, target, immersion, buoyancy, backlash = (self._force, self._target, self._immersion, self._buoyancy,
                                                        self._backlash)
        end = force + self.count
        if characteristic:
            bank.set_commanded(out[target:immersion], out[backlash:backlash + self.count])
        pl.state = out[WORK_STATE:WORK_STATE + 12]
        bank.force_n = out[force:target]
        pl.immersion = out[immersion:buoyancy]
        if pending:
            pl.constants.buoyancy = out[buoyancy]
            pl.events.consume_buoyancy(int(out[buoyancy + 1]))
        keep = min(n, pl._history.maxlen or n)
        pl._history.extend(map(tuple, history[n - keep:].tolist()))
        self._work = work
        self._given = (out[WORK_STATE:WORK_STATE + 12], out[force:end], list(bank.target_n),
                       out[immersion:buoyancy], list(bank.backlash_n), pl.constants.buoyancy)
