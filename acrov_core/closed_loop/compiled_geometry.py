"""The compiled plant for a general thruster geometry (``[[thrusters.units]]``): the geometry as arrays.

:mod:`~acrov_core.closed_loop.compiled_plant` compiles the AC-ROV's six thrusters, whose
allocation and wrench are eq. 7.4's closed form. A plant file's units that are not those six
(the BlueROV2 Heavy's eight) run here instead: the same derivative (that module's
``derivative_kernel``), RK4 step, events and sensor history (this module's step functions,
the AC-ROV kernel's text as functions), with the geometry handed to the kernels as one
float array, a row per thruster (:func:`pack_geometry`): its column of ``B`` (axis and
moment arm), its mount [m], its row of the allocation's weighted pseudo-inverse, its limits
[N] and its side gains. Each step repeats the Python reference's operations in its order
(:meth:`Plant._body_wrench <acrov_core.closed_loop.simulation.Plant._body_wrench>` and
``_propeller_immersion`` for units, :meth:`GeometryAllocator.allocate
<acrov_core.plant.allocation.GeometryAllocator.allocate>`'s products, which are written as
fixed-order sums for this reason), so a run gives the same floats.

The priority solve (``priority = "depth"`` when the pseudo-inverse's thrusts leave a limit)
is a sequence of linear programmes solved by HiGHS: the kernel reports that it is needed,
the glue solves it with the very :meth:`GeometryAllocator.fit_by_priority
<acrov_core.plant.allocation.GeometryAllocator.fit_by_priority>` the reference calls, and
the kernel is called again with those thrusts. A period within the limits (almost every
one) is one compiled call.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from acrov_core.numba_cache import install as install_shared_cache
from acrov_core.plant.allocation import GeometryAllocator
from acrov_core.plant.thrusters import Allocation, SaturationPriority, allocator_for
from acrov_core.signals import Wrench

from .compiled_plant import (_PITCH_GUARD, PARAM_SIZE, CompiledPlant, Plant, _PROP_D, _TC, _HULL_H, _HYSTERESIS,
                             _DEAD_ZONE, _SHIFT, _ASYMMETRIC, derivative_kernel, pack_params, truth_into)
from .plant_outputs import Drive, TrueState

install_shared_cache()  # before the first njit: cached by the sources' content (acrov_core/numba_cache.py)

__all__ = ["GEO_SIZE", "pack_geometry", "pack_geometry_params", "io_layout", "advance_geometry", "period_geometry",
           "CompiledGeometryPlant", "lag_step", "buoyancy_due", "impact_loads", "rk4_step", "measurable_row",
           "characteristic"]

#: Columns of one thruster's row of :func:`pack_geometry`: B's column (6), the mount (3), the
#: pseudo-inverse's row (6), the reverse and forward limits, the forward and reverse gains.
G_COLUMN, G_MOUNT, G_PINV, G_LOW, G_HIGH, G_FORWARD, G_REVERSE = 0, 6, 9, 15, 16, 17, 18
GEO_SIZE = 19
#: After :func:`~acrov_core.closed_loop.compiled_plant.pack_params`' vector (and its 4 work
#: slots): clip (1.0) or fit by priority (0.0), then which of the six axes are actuated.
_P_CLIP = PARAM_SIZE + 4
_P_ACTUATED = PARAM_SIZE + 5
_P_EXTRA = 7
#: The allocation's tolerance (allocation._TOL): a thrust this far beyond a limit is "over".
_TOL = 1e-9

# The in-out vector of period_geometry: fixed slots, then the per-thruster ones (IO_UNITS on).
IO_WRENCH, IO_HORIZONTAL, IO_APPLIED, IO_CUT, IO_TRUTH, IO_SOLVE, IO_ASKED, IO_UNITS = 0, 2, 5, 7, 9, 12, 13, 19


def io_layout(count: int) -> tuple[int, int, int, int]:
    """(thrust, requested, saturated, size): where the per-thruster slots of the in-out vector start, and its size."""
    return IO_UNITS, IO_UNITS + count, IO_UNITS + 2 * count, IO_UNITS + 3 * count


def pack_geometry(allocator: GeometryAllocator, forward_gain: tuple[float, ...],
                  reverse_gain: tuple[float, ...]) -> np.ndarray:
    """The geometry as the kernels' array: one row of :data:`GEO_SIZE` per thruster (see ``G_*``).

    Parameters
    ----------
    allocator : GeometryAllocator
        The plant's allocation (its matrix ``B``, pseudo-inverse and limits [N]).
    forward_gain, reverse_gain : tuple of float
        The thrusters' side gains (``ThrusterParams``).
    """
    out = np.zeros((allocator.n, GEO_SIZE))
    for i, unit in enumerate(allocator.units):
        out[i, G_COLUMN:G_COLUMN + 6] = allocator.matrix[:, i]
        out[i, G_MOUNT:G_MOUNT + 3] = unit.position_m
        out[i, G_PINV:G_PINV + 6] = allocator.pinv[i]
        out[i, G_LOW], out[i, G_HIGH] = allocator.low[i], allocator.high[i]
        out[i, G_FORWARD], out[i, G_REVERSE] = forward_gain[i], reverse_gain[i]
    return out


def pack_geometry_params(plant: Plant, allocator: GeometryAllocator) -> np.ndarray:
    """:func:`~acrov_core.closed_loop.compiled_plant.pack_params`' vector with the allocation's flags after it."""
    extra = np.zeros(_P_EXTRA)
    extra[0] = float(allocator.clip)
    for k in allocator.actuated:
        extra[1 + k] = 1.0
    return np.concatenate([pack_params(plant), extra])


# The pieces of advance_kernel's step, as functions (inlined in numba's IR). The AC-ROV's kernel keeps them
# written out: built from these, its period measured 25 % slower (docs/simulator.md).


@njit(cache=True, nogil=True, inline="always")
def lag_step(force: np.ndarray, target: np.ndarray, mean: np.ndarray, count: int, tc: float, dt: float) -> None:
    """:meth:`ThrusterBank.step <acrov_core.plant.thrusters.ThrusterBank.step>`'s first-order lag of ``count`` thrusters.

    ``force`` [N] moves towards ``target`` over ``dt`` [s] with the time constant ``tc`` [s] (0:
    at once), in place; ``mean`` receives each force's exact mean over the step.
    """
    decay = 0.0 if tc <= 0.0 else math.exp(-dt / tc)
    mean_gain = 0.0 if tc <= 0.0 else tc / dt * (1.0 - decay)
    for i in range(count):
        gap = force[i] - target[i]
        mean[i] = target[i] + gap * mean_gain
        force[i] = target[i] + gap * decay


@njit(cache=True, nogil=True, inline="always")
def buoyancy_due(buoy_events: np.ndarray, nxt: int, t: float, buoyancy: float) -> tuple[float, int]:
    """:meth:`EventSchedule.buoyancy_due <acrov_core.plant.environment.EventSchedule.buoyancy_due>` at ``t`` [s].

    ``buoy_events`` the pending (t_s, delta_n) pairs flattened, ``nxt`` the first not applied;
    returns the buoyancy [N] with the due changes added and the next pending index.
    """
    total = 0.0
    due = False
    while nxt < buoy_events.shape[0] // 2 and buoy_events[2 * nxt] <= t:
        total += buoy_events[2 * nxt + 1]
        nxt += 1
        due = True
    if due and total != 0.0:
        buoyancy += total
    return buoyancy, nxt


@njit(cache=True, nogil=True, inline="always")
def impact_loads(impacts: np.ndarray, tm: float, buoyancy: float, p: np.ndarray, loads: np.ndarray) -> int:
    """:meth:`EventSchedule.load <acrov_core.plant.environment.EventSchedule.load>` at ``tm`` [s], into ``p`` and ``loads``.

    Writes the earth-frame force at the origin [N] and the buoyancy [N] into ``p``'s work slots,
    the impacts with a moment into ``loads``' first rows; returns how many rows.
    """
    fx = fy = fz = 0.0
    n_loads = 0
    for j in range(impacts.shape[0]):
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
    return n_loads


@njit(cache=True, nogil=True, inline="always")
def rk4_step(state: np.ndarray, p: np.ndarray, t1: float, t2: float, t3: float, t4: float, t5: float, t6: float,
             loads: np.ndarray, n_loads: int, dt: float, k1: np.ndarray, k2: np.ndarray, k3: np.ndarray,
             k4: np.ndarray, tmp: np.ndarray) -> None:
    """``simulation._rk4``: one step of ``dt`` [s] of ``state`` in place (``k1..k4``, ``tmp``: scratch (12,))."""
    derivative_kernel(state, p, t1, t2, t3, t4, t5, t6, loads, n_loads, k1)
    for i in range(12):
        tmp[i] = state[i] + 0.5 * dt * k1[i]
    derivative_kernel(tmp, p, t1, t2, t3, t4, t5, t6, loads, n_loads, k2)
    for i in range(12):
        tmp[i] = state[i] + 0.5 * dt * k2[i]
    derivative_kernel(tmp, p, t1, t2, t3, t4, t5, t6, loads, n_loads, k3)
    for i in range(12):
        tmp[i] = state[i] + dt * k3[i]
    derivative_kernel(tmp, p, t1, t2, t3, t4, t5, t6, loads, n_loads, k4)
    hh = dt / 6.0
    for i in range(12):
        state[i] = state[i] + hh * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, nogil=True, inline="always")
def measurable_row(state: np.ndarray, h_hull: float, history: np.ndarray, row: int) -> None:
    """``Plant._measurable`` (kinematics.euler_rates, hydrostatics.top_depth) into ``history[row]``."""
    phi, theta = state[3], state[4]
    cphi, sphi = math.cos(phi), math.sin(phi)
    if not -_PITCH_GUARD <= theta <= _PITCH_GUARD:
        theta = max(-_PITCH_GUARD, min(_PITCH_GUARD, theta))
    tth = math.tan(theta)
    pp, q, r = state[9], state[10], state[11]
    history[row, 0] = state[2] - 0.5 * h_hull
    history[row, 1] = state[3]
    history[row, 2] = state[4]
    history[row, 3] = state[5]
    history[row, 4] = pp + sphi * tth * q + cphi * tth * r
    history[row, 5] = cphi * q - sphi * r
    history[row, 6] = (sphi * q + cphi * r) / math.cos(theta)
    history[row, 7] = state[0]
    history[row, 8] = state[1]


@njit(cache=True, nogil=True, inline="always")
def characteristic(c: float, pos: float, half: float, d: float, shift: bool, asymmetric: bool, forward: float,
                   reverse: float) -> tuple[float, float]:
    """:meth:`ThrusterBank.characteristic <acrov_core.plant.thrusters.ThrusterBank.characteristic>` of one command.

    ``c`` the command [N], ``pos`` the backlash's position [N], ``half`` half its width, ``d``
    the dead zone [N], ``forward`` and ``reverse`` the side gains; returns the new position and
    the target force [N].
    """
    if c > pos + half:
        pos = c - half
    elif c < pos - half:
        pos = c + half
    if abs(pos) < d:
        return pos, 0.0
    out = (pos - d if pos > 0.0 else pos + d) if shift else pos
    if asymmetric:
        out *= forward if out > 0.0 else reverse
    return pos, out


@njit(cache=True, nogil=True)
def _allocate(p: np.ndarray, geo: np.ndarray, io: np.ndarray, given: int) -> bool:
    """:meth:`GeometryAllocator.allocate` and ``allocate_wrench``'s applied wrench and cut axes, into ``io``.

    ``given`` 1: the thrusts are already in ``io`` (the glue's priority solve). Returns False,
    with ``io[IO_SOLVE]`` 1.0 and the asked wrench and requested thrusts written, when a
    thrust is beyond a limit and the allocation fits by priority: the glue solves and calls again.
    """
    n = geo.shape[0]
    it, ir, isat = IO_UNITS, IO_UNITS + n, IO_UNITS + 2 * n
    io[IO_SOLVE] = 0.0
    raw = (io[IO_HORIZONTAL], io[IO_HORIZONTAL + 1], io[IO_WRENCH], 0.0, io[IO_WRENCH + 1], io[IO_HORIZONTAL + 2])
    for k in range(6):
        a = raw[k]
        io[IO_ASKED + k] = a if p[_P_ACTUATED + k] != 0.0 and math.isfinite(a) else 0.0
    any_over = False
    for i in range(n):  # GeometryAllocator.requested_for
        r = 0.0
        for j in range(6):
            r += geo[i, G_PINV + j] * io[IO_ASKED + j]
        io[ir + i] = r
        low, high = geo[i, G_LOW], geo[i, G_HIGH]
        over = r > high * (1 + _TOL) or r < low * (1 + _TOL)
        edge = r >= high * (1 - _TOL) or r <= low * (1 - _TOL)
        io[isat + i] = 1.0 if over or edge else 0.0
        any_over = any_over or over
    if any_over and p[_P_CLIP] == 0.0 and given == 0:
        io[IO_SOLVE] = 1.0
        return False
    if given == 0:
        for i in range(n):  # np.clip
            r, low, high = io[ir + i], geo[i, G_LOW], geo[i, G_HIGH]
            io[it + i] = low if r < low else (high if r > high else r)
    heave = pitch = 0.0
    for i in range(n):  # GeometryAllocator.wrench_of, its heave and pitch rows
        heave += geo[i, G_COLUMN + 2] * io[it + i]
    for i in range(n):
        pitch += geo[i, G_COLUMN + 4] * io[it + i]
    io[IO_APPLIED], io[IO_APPLIED + 1] = heave, pitch
    io[IO_CUT] = 1.0 if abs(heave - io[IO_WRENCH]) > 1e-9 else 0.0
    io[IO_CUT + 1] = 1.0 if abs(pitch - io[IO_WRENCH + 1]) > 1e-9 else 0.0
    return True


@njit(cache=True, nogil=True)
def _characteristic(work: np.ndarray, p: np.ndarray, geo: np.ndarray, io: np.ndarray) -> None:
    """:meth:`ThrusterBank.command <acrov_core.plant.thrusters.ThrusterBank.command>` of the ``n`` thrusts in ``io``."""
    n = geo.shape[0]
    target, backlash = 12 + n, 14 + 3 * n
    half, d = 0.5 * p[_HYSTERESIS], p[_DEAD_ZONE]
    shift, asymmetric = p[_SHIFT] != 0.0, p[_ASYMMETRIC] != 0.0
    for i in range(n):
        work[backlash + i], work[target + i] = characteristic(
            io[IO_UNITS + i], work[backlash + i], half, d, shift, asymmetric, geo[i, G_FORWARD], geo[i, G_REVERSE])


_ADVANCE_SIGNATURE = ("float64(float64[::1], float64[::1], float64[:, ::1], int64, float64, int64, float64[::1],"
                      " float64[:, ::1], float64[:, ::1])")


@njit(_ADVANCE_SIGNATURE, cache=True, nogil=True)
def advance_geometry(work: np.ndarray, p: np.ndarray, geo: np.ndarray, n: int, dt: float, steps0: int,
                     buoy_events: np.ndarray, impacts: np.ndarray, history: np.ndarray) -> float:
    """``n`` plant steps of :meth:`Plant.advance <acrov_core.closed_loop.simulation.Plant.advance>` for units.

    As :func:`~acrov_core.closed_loop.compiled_plant.advance_kernel`, with ``geo``
    (:func:`pack_geometry`) for the thrusters; ``work`` holds the state (12), then per
    thruster its force, target and immersion, the buoyancy [N], the count of buoyancy
    changes applied and per thruster the characteristic's memory (``14 + 4 count``).

    Returns
    -------
    float
        The simulated time at the end [s].
    """
    m = geo.shape[0]
    f0, t0, i0, b0 = 12, 12 + m, 12 + 2 * m, 12 + 3 * m
    state = work[0:12].copy()
    force = work[f0:f0 + m].copy()
    target = work[t0:t0 + m].copy()
    immersion = work[i0:i0 + m].copy()
    tc, d, h_hull = p[_TC], p[_PROP_D], p[_HULL_H]
    loads = np.zeros((max(impacts.shape[0], 1), 6))
    mean = np.zeros(m)
    tau = np.zeros(6)
    k1, k2, k3, k4, tmp = np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(12)
    buoyancy = work[b0]
    nxt = 0
    steps = steps0
    t = steps * dt
    for _ in range(n):
        buoyancy, nxt = buoyancy_due(buoy_events, nxt, t, buoyancy)
        lag_step(force, target, mean, m, tc, dt)
        # Plant._propeller_immersion (each mount's depth), then Plant._body_wrench (B's columns)
        z, phi, theta = state[2], state[3], state[4]
        cth, sth, cphi, sphi = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
        for i in range(m):
            centre = z - sth * geo[i, G_MOUNT] + cth * sphi * geo[i, G_MOUNT + 1] + cth * cphi * geo[i, G_MOUNT + 2]
            f = (centre + 0.5 * d) / d
            immersion[i] = 0.0 if f <= 0.0 else (1.0 if f >= 1.0 else f)
        for j in range(6):
            tau[j] = 0.0
        for i in range(m):
            fk = mean[i] * immersion[i]
            for j in range(6):
                tau[j] += fk * geo[i, G_COLUMN + j]
        n_loads = impact_loads(impacts, t + 0.5 * dt, buoyancy, p, loads)
        rk4_step(state, p, tau[0], tau[1], tau[2], tau[3], tau[4], tau[5], loads, n_loads, dt, k1, k2, k3, k4, tmp)
        steps += 1
        t = steps * dt
        measurable_row(state, h_hull, history, steps - steps0 - 1)
    work[0:12] = state
    work[f0:f0 + m] = force
    work[i0:i0 + m] = immersion
    work[b0] = buoyancy
    work[b0 + 1] = nxt
    return t


@njit(_ADVANCE_SIGNATURE[:-1] + ", float64[::1], int64)", cache=True, nogil=True)
def period_geometry(work: np.ndarray, p: np.ndarray, geo: np.ndarray, n: int, dt: float, steps0: int,
                    buoy_events: np.ndarray, impacts: np.ndarray, history: np.ndarray, io: np.ndarray,
                    given: int) -> float:
    """One control period after the controller for units: allocation, truth, characteristic, ``n`` steps.

    As :func:`~acrov_core.closed_loop.compiled_plant.period_kernel`, for :func:`advance_geometry`'s
    arguments. ``io`` in: the wrench (``IO_WRENCH``: heave [N], pitch [N m]), the horizontal
    inputs (``IO_HORIZONTAL``: surge [N], sway [N], yaw [N m]) and, with ``given`` 1, the
    thrusts [N]; out: the applied heave and pitch, the cut axes, the true depth [m], depth rate
    [m/s] and pitch rate [rad/s] before the period, and per thruster (:func:`io_layout`) the
    thrusts, requested thrusts and saturation flags.

    Returns
    -------
    float
        The simulated time at the end [s]; NaN, nothing advanced, when the priority solve is
        needed (``io[IO_SOLVE]`` 1.0).
    """
    if not _allocate(p, geo, io, given):
        return math.nan
    truth_into(work, p, io, IO_TRUTH)
    _characteristic(work, p, geo, io)
    return advance_geometry(work, p, geo, n, dt, steps0, buoy_events, impacts, history)


class CompiledGeometryPlant(CompiledPlant):
    """:class:`~acrov_core.closed_loop.compiled_plant.CompiledPlant` for a plant whose thrusters are units."""

    def __init__(self, plant: Plant) -> None:
        thrusters = plant.config.thrusters
        self.allocator = allocator_for(thrusters)
        super().__init__(plant)
        self.params = pack_geometry_params(plant, self.allocator)
        self.geometry = pack_geometry(self.allocator, thrusters.forward_gain, thrusters.reverse_gain)
        self._fit = thrusters.priority is SaturationPriority.depth
        self._io = np.zeros(io_layout(self.count)[3])

    def advance(self, n: int, dt: float) -> None:
        """``n`` plant steps of ``dt`` [s] with the thrusters' targets already commanded."""
        work, pending, buoy, history = self._load(n)
        self.plant.t_s = advance_geometry(work, self.params, self.geometry, n, dt, self.plant._steps, buoy,
                                          self._packed_impacts(), history)
        self._store(work, n, pending, history)

    def drive(self, wrench: Wrench, horizontal: tuple[float, float, float], n: int) -> Drive:
        """:meth:`Plant.drive <acrov_core.closed_loop.simulation.Plant.drive>` over ``n`` plant steps.

        One :func:`period_geometry` call, two when the thrusts need the priority solve (done in
        between by the allocator the Python engine uses, on the kernel's asked wrench and requested thrusts).
        """
        pl = self.plant
        dt = pl.config.plant_dt_s
        state, t_s = pl.state, pl.t_s
        work, pending, buoy, history = self._load(n)
        io, impacts = self._io, self._packed_impacts()
        thrust, requested, saturated, _ = io_layout(self.count)
        io[IO_WRENCH], io[IO_WRENCH + 1] = wrench.tau_z_n, wrench.tau_theta_nm
        io[IO_HORIZONTAL], io[IO_HORIZONTAL + 1], io[IO_HORIZONTAL + 2] = horizontal
        end = period_geometry(work, self.params, self.geometry, n, dt, pl._steps, buoy, impacts, history, io, 0)
        if io[IO_SOLVE] != 0.0:
            io[thrust:thrust + self.count] = self.allocator.fit_by_priority(
                io[IO_ASKED:IO_ASKED + 6].copy(), io[requested:requested + self.count].copy())
            end = period_geometry(work, self.params, self.geometry, n, dt, pl._steps, buoy, impacts, history, io, 1)
        pl.t_s = end
        self._store(work, n, pending, history, characteristic=True)
        pl.thrust_n = list(pl.thrusters.force_n)
        out = io.tolist()
        kept = io.copy()
        c = self.count
        alloc = Allocation(thrust_n=kept[thrust:thrust + c], requested_n=kept[requested:requested + c],
                           saturated=kept[saturated:saturated + c].astype(bool),
                           applied=(out[IO_APPLIED], out[IO_APPLIED + 1]))
        truth = TrueState(t_s=t_s, eta=tuple(state[:6]), nu=tuple(state[6:]), depth_m=out[IO_TRUTH],
                          depth_rate_mps=out[IO_TRUTH + 1], pitch_rate_radps=out[IO_TRUTH + 2])
        return Drive(allocation=alloc, applied=Wrench(out[IO_APPLIED], out[IO_APPLIED + 1]),
                     saturated=(out[IO_CUT] != 0.0, out[IO_CUT + 1] != 0.0), truth=truth)
