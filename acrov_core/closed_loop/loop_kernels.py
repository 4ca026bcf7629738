"""The closed loop's periods as kernels: sensors, reference, controller, allocation and plant in one compiled call.

:class:`~acrov_core.closed_loop.simulation.Simulation` steps one control period at a time in
Python, the plant (:mod:`.compiled_plant`, :mod:`.compiled_geometry`) and the controller
(:mod:`acrov_core.controllers.kernel`) compiled but the glue between them interpreted. For a
batch run the entry points here run many periods per call instead: the sensor packet
(:meth:`SensorSuite.measure <acrov_core.sensing.sensors.SensorSuite.measure>`'s noise,
quantisation and depth-rate observer, on the noise the suite itself draws, handed over as an
array), the reference (sampled up front, :meth:`PlanReference.references
<acrov_core.trajectories.interpolation.PlanReference.references>`), the controller's kernel, the
allocation and the plant's steps (the plant's own period kernels), each period's values written
into preallocated rows that :mod:`.compiled_loop` turns into the recorded series. Each stage
repeats its Python original's operations in the same order: a run gives the same floats
(``tests/core/closed_loop/test_compiled_loop.py``).

This module is a kernel module (:func:`~acrov_core.controllers.kernel.kernel`): its entry points
are compiled with the controllers' (:func:`~acrov_core.controllers.kernel.compiled`), cached by
:mod:`acrov_core.numba_cache` under the hash of every compiled package's sources, so an edit of
the plant or of a controller recompiles the loop that inlines them. It imports the compiled
plant, hence numba: only the simulation's compiled engine imports it, for batches.
"""

from __future__ import annotations

import math

import numpy as np

from acrov_core.controllers.kernel import entry, kernel
from acrov_core.controllers.l1.family import IO_SIZE as L1_IO_SIZE
from acrov_core.controllers.l1.family import (FIT_NONE, O_FINITE, O_FIT, O_IO, O_OUTPUT, O_PITCH, O_RESERVE, O_ROLL,
                                              O_SHAPED, O_TAU, O_TERMS, O_UP, T_AUX, T_U_A, T_U_M, T_U_P, TERMS_SIZE,
                                              l1_family_output, l1_family_step, l1_feedback, l1_load, l1_pend,
                                              l1_terms_into)
from acrov_core.controllers.l1_extended import _AUG_IO_SIZE as AUG_IO_SIZE
from acrov_core.controllers.l1_extended import _LIMITED as AUG_LIMITED
from acrov_core.controllers.l1_extended import _REF as AUG_REF
from acrov_core.controllers.l1_extended import _S_RESERVE as AUG_RESERVE
from acrov_core.controllers.l1_extended import _U_A as AUG_U_A
from acrov_core.controllers.l1_extended import _U_L1 as AUG_U_L1
from acrov_core.controllers.l1_extended import _U_P as AUG_U_P
from acrov_core.controllers.l1_extended import (nonlinear_p, np_delta, pid_augmentation_step,
                                                saturated_augmentation_step)
from acrov_core.controllers.nasf import IO_SIZE as NASF_IO_SIZE
from acrov_core.controllers.nasf import OUTPUT as NASF_OUTPUT
from acrov_core.controllers.nasf import nasf_load, nasf_step
from acrov_core.controllers.pid import IO_SIZE as PID_IO_SIZE
from acrov_core.controllers.pid import pid_load, pid_step
from acrov_core.controllers.pid_axis import AXIS_SIZE, INTEGRAL, OUTPUT

from .compiled_geometry import period_geometry
from .compiled_plant import period_kernel

__all__ = ["SENSE_SIZE", "PACKET_SIZE", "INPUT_SIZE", "LOOP_SIZE", "LAYOUT_SIZE", "TRUTH_SIZE", "drive_size",
           "S_DEPTH_NOISE", "S_DEPTH_QUANTUM", "S_ANGLE_NOISE", "S_ANGLE_QUANTUM", "S_RATE_NOISE", "S_RATE_QUANTUM",
           "S_ALPHA", "S_BETA", "S_PERIOD", "S_HAS_DEPTH", "S_DEPTH", "S_RATE",
           "P_T", "P_DEPTH", "P_ROLL", "P_PITCH", "P_YAW", "P_DEPTH_RATE", "P_ROLL_RATE", "P_PITCH_RATE",
           "P_YAW_RATE", "P_X", "P_Y", "I_NOISE", "I_REF",
           "L_K0", "L_RESUME", "L_SAT_Z", "L_SAT_THETA", "L_CONSUMED", "L_T", "L_SOLVE", "L_USABLE", "L_SHAPED_Z",
           "L_SHAPED_THETA",
           "D_WRENCH", "D_APPLIED", "D_CUT", "D_THRUST", "measure_into", "plant_period", "sense_period",
           "keep_state", "l1_augmentation", "pid_run", "nasf_run", "l1_run", "TERMS_SIZE"]

# The sensors' vector: SensorParams' noise and quanta, the observer's gains, then its state.
S_DEPTH_NOISE, S_DEPTH_QUANTUM, S_ANGLE_NOISE, S_ANGLE_QUANTUM, S_RATE_NOISE, S_RATE_QUANTUM = range(6)
S_ALPHA, S_BETA, S_PERIOD, S_HAS_DEPTH, S_DEPTH, S_RATE = range(6, 12)
SENSE_SIZE = 12
# A packet's row: SensorSample's floats in its order (valid is always True: no dropouts here).
P_T, P_DEPTH, P_ROLL, P_PITCH, P_YAW, P_DEPTH_RATE, P_ROLL_RATE, P_PITCH_RATE, P_YAW_RATE, P_X, P_Y = range(11)
PACKET_SIZE = 11
# A period's inputs: the packet's 7 noise draws, then the reference (Reference's 6 floats in its order).
I_NOISE, I_REF = 0, 7
INPUT_SIZE = 13
# The true state before the period (12), then its depth [m], depth rate [m/s] and pitch rate [rad/s] (TrueState's).
TRUTH_SIZE = 15
# The loop's vector: the first period of this call, whether it resumes a period the glue solved
# the allocation of, the axes cut last period, the buoyancy changes applied, the time, whether a solve is due.
# The L1's: its last usable period (-1: none) and the axes its depth-first fit cut there.
L_K0, L_RESUME, L_SAT_Z, L_SAT_THETA, L_CONSUMED, L_T, L_SOLVE, L_USABLE, L_SHAPED_Z, L_SHAPED_THETA = range(10)
LOOP_SIZE = 10
# The plant's in-out layout (the plant kernel's IO_* slots): applied, cut, truth, thrusts, saturated,
# the solve flag (-1: none), whether the geometry kernels run, the work vector's force and applied-count slots.
_A_APPLIED, _A_CUT, _A_TRUTH, _A_THRUST, _A_SATURATED, _A_SOLVE, _A_GEOMETRY, _A_FORCE, _A_COUNT = range(9)
LAYOUT_SIZE = 9
# A period's drive row: the commanded and applied wrenches, the cut axes, then per thruster its
# force before the period, its saturated command and whether it saturated.
D_WRENCH, D_APPLIED, D_CUT, D_THRUST = 0, 2, 4, 6


def drive_size(count: int) -> int:
    """Columns of a drive row for ``count`` thrusters."""
    return D_THRUST + 3 * count


@kernel
def measure_into(sense: np.ndarray, noise: np.ndarray, h: np.ndarray, t: float, packet: np.ndarray) -> None:
    """:meth:`SensorSuite.measure <acrov_core.sensing.sensors.SensorSuite.measure>` without dropouts, into ``packet``.

    ``h`` the delayed measurable row (:meth:`Plant._measurable
    <acrov_core.closed_loop.simulation.Plant._measurable>`: depth, Euler angles and rates, x, y),
    ``noise`` its 7 draws, ``t`` the time [s]; ``sense`` the sensors' vector (``S_*``), whose
    observer state is updated. ``np.rint(v / q) * q + 0.0`` is ``round(v / q) * q``: both round half
    to even, an integral float converts exactly, and the ``+ 0.0`` turns rint's -0.0 into the 0.0
    that Python's integer zero gives.
    """
    q = sense[S_DEPTH_QUANTUM]
    depth = h[0] + sense[S_DEPTH_NOISE] * noise[0]
    if q > 0.0:
        depth = np.rint(depth / q) * q + 0.0
    sa, qa = sense[S_ANGLE_NOISE], sense[S_ANGLE_QUANTUM]
    roll, pitch, yaw = h[1] + sa * noise[1], h[2] + sa * noise[2], h[3] + sa * noise[3]
    if qa > 0.0:
        roll, pitch, yaw = (np.rint(roll / qa) * qa + 0.0, np.rint(pitch / qa) * qa + 0.0,
                            np.rint(yaw / qa) * qa + 0.0)
    sr, qr = sense[S_RATE_NOISE], sense[S_RATE_QUANTUM]
    dphi, dtheta, dpsi = h[4] + sr * noise[4], h[5] + sr * noise[5], h[6] + sr * noise[6]
    if qr > 0.0:
        dphi, dtheta, dpsi = (np.rint(dphi / qr) * qr + 0.0, np.rint(dtheta / qr) * qr + 0.0,
                              np.rint(dpsi / qr) * qr + 0.0)
    # DepthRateEstimator.update
    if sense[S_HAS_DEPTH] == 0.0:
        sense[S_HAS_DEPTH], sense[S_DEPTH] = 1.0, depth
    else:
        predicted = sense[S_DEPTH] + sense[S_PERIOD] * sense[S_RATE]
        if not math.isfinite(depth):
            sense[S_DEPTH] = predicted
        else:
            residual = depth - predicted
            sense[S_DEPTH] = predicted + sense[S_ALPHA] * residual
            sense[S_RATE] += sense[S_BETA] * residual / sense[S_PERIOD]
    packet[P_T], packet[P_DEPTH], packet[P_ROLL], packet[P_PITCH], packet[P_YAW] = t, depth, roll, pitch, yaw
    packet[P_DEPTH_RATE], packet[P_ROLL_RATE], packet[P_PITCH_RATE], packet[P_YAW_RATE] = (
        sense[S_RATE], dphi, dtheta, dpsi)
    packet[P_X], packet[P_Y] = h[7], h[8]


@kernel
def plant_period(k: int, tau_z: float, tau_theta: float, work: np.ndarray, pp: np.ndarray, geo: np.ndarray,
                 lay: np.ndarray, n: int, dt: float, steps0: int, buoy: np.ndarray, impacts: np.ndarray,
                 hist: np.ndarray, first: int, pio: np.ndarray, loop: np.ndarray, truth: np.ndarray,
                 drive: np.ndarray, resume: bool) -> bool:
    """Period ``k``'s allocation and plant steps (``Plant.drive``), its row of ``truth`` and ``drive``.

    ``hist`` holds the measurable rows (:func:`pid_run`); the period's ``n`` rows are written
    from row ``first + k n``. Returns False, nothing advanced, when the geometry's allocation
    needs the priority solve (``loop[L_SOLVE]`` 1.0): the glue solves it and resumes the period.
    """
    m = (drive.shape[1] - D_THRUST) // 3
    f0 = lay[_A_FORCE]
    if not resume:
        for i in range(12):
            truth[k, i] = work[i]
        for i in range(m):
            drive[k, D_THRUST + i] = work[f0 + i]
        pio[0], pio[1] = tau_z, tau_theta  # IO_WRENCH of both plant kernels
        pio[2] = pio[3] = pio[4] = 0.0  # IO_HORIZONTAL: a batch flies no horizontal inputs
    steps = steps0 + k * n
    consumed = int(loop[L_CONSUMED])
    pending = buoy[2 * consumed:]
    rows = hist[first + k * n:first + (k + 1) * n]
    if lay[_A_GEOMETRY] != 0:
        end = period_geometry(work, pp, geo, n, dt, steps, pending, impacts, rows, pio, 1 if resume else 0)
        if math.isnan(end):
            loop[L_SOLVE] = 1.0
            return False
    else:
        end = period_kernel(work, pp, n, dt, steps, pending, impacts, rows, pio)
    loop[L_SOLVE] = 0.0
    loop[L_CONSUMED] = consumed + work[lay[_A_COUNT]]
    loop[L_T] = end
    at = lay[_A_TRUTH]
    truth[k, 12], truth[k, 13], truth[k, 14] = pio[at], pio[at + 1], pio[at + 2]
    drive[k, D_WRENCH], drive[k, D_WRENCH + 1] = pio[0], pio[1]
    applied, cut = lay[_A_APPLIED], lay[_A_CUT]
    drive[k, D_APPLIED], drive[k, D_APPLIED + 1] = pio[applied], pio[applied + 1]
    drive[k, D_CUT], drive[k, D_CUT + 1] = pio[cut], pio[cut + 1]
    thrust, saturated = lay[_A_THRUST], lay[_A_SATURATED]
    for i in range(m):
        drive[k, D_THRUST + m + i] = pio[thrust + i]
        drive[k, D_THRUST + 2 * m + i] = pio[saturated + i]
    loop[L_SAT_Z], loop[L_SAT_THETA] = pio[cut], pio[cut + 1]
    return True


_RUN_SIGNATURE = ("int64(float64[::1], float64[::1], int64[::1], float64[::1], float64[::1], float64[::1],"
                  " float64[::1], float64[::1], float64[:, ::1],"
                  " int64[::1], int64, float64, int64, float64[::1], float64[:, ::1], float64[:, ::1], float64[:, ::1],"
                  " float64[::1], float64[::1], float64[:, ::1], float64[:, ::1], float64[:, ::1], float64[:, ::1])")


@kernel
def sense_period(k: int, steps0: int, n: int, dt: float, sense: np.ndarray, inputs: np.ndarray, hist: np.ndarray,
                 packets: np.ndarray, loop: np.ndarray) -> None:
    """Period ``k``'s packet (``Plant.sample``: the row ``delay`` steps back, measured at the period's time)."""
    t = (steps0 + k * n) * dt if k > 0 else loop[L_T]  # Plant.t_s: steps dt (or as given at period 0)
    measure_into(sense, inputs[k, I_NOISE:I_NOISE + 7], hist[k * n], t, packets[k])


@kernel
def keep_state(states: np.ndarray, k: int, cs: np.ndarray) -> None:
    """The controller's state after period ``k`` (its internal state, read once the run is over)."""
    for i in range(cs.shape[0]):
        states[k, i] = cs[i]


@entry(_RUN_SIGNATURE)
def pid_run(cp: np.ndarray, cs: np.ndarray, cl: np.ndarray, ca: np.ndarray, cq: np.ndarray, sense: np.ndarray, work: np.ndarray, pp: np.ndarray, geo: np.ndarray,
            lay: np.ndarray, n: int, dt: float, steps0: int, buoy: np.ndarray, impacts: np.ndarray,
            hist: np.ndarray, inputs: np.ndarray, pio: np.ndarray, loop: np.ndarray, packets: np.ndarray,
            truth: np.ndarray, drive: np.ndarray, states: np.ndarray) -> int:
    """The PID's periods from ``loop[L_K0]`` to the last row of ``inputs``: ``Simulation.step`` each.

    Parameters
    ----------
    cp, cs, cl, ca, cq : ndarray
        The controller's parameters and state (:func:`~acrov_core.controllers.pid.pid_step`; ``cs`` is
        updated); the L1 family's layout, augmentation state and parameters (:func:`l1_run`; unused here).
    sense : ndarray (SENSE_SIZE,)
        The sensors' vector (``S_*``), the observer's state updated.
    work, pp, geo, lay : ndarray
        The plant kernel's work vector (updated) and parameters, the geometry's rows (none:
        the AC-ROV's kernel) and the in-out layout.
    n, dt, steps0 : int, float, int
        Plant steps per period, their length [s], the plant's step count at period 0.
    buoy, impacts : ndarray
        The buoyancy changes pending at period 0 (flattened) and the packed impacts.
    hist : ndarray (delay + 1 + periods n, 9)
        The measurable rows: the sensor history before period 0, then written.
    inputs : ndarray (periods, INPUT_SIZE)
        Each period's noise and reference.
    pio, loop : ndarray
        The plant's in-out vector, the loop's vector (``L_*``: in and out).
    packets, truth, drive, states : ndarray (periods, ...)
        Written: each period's packet, true state, drive row and the controller's state after it.

    Returns
    -------
    int
        The periods done (all: ``inputs``' rows), or the period whose allocation needs the
        priority solve (``loop[L_SOLVE]``): the glue solves it and calls again resuming there.
    """
    io = np.zeros(PID_IO_SIZE)
    periods: int = inputs.shape[0]
    k0 = int(loop[L_K0])
    resume = loop[L_RESUME] != 0.0
    first = hist.shape[0] - periods * n  # the history's rows before period 0: delay + 1
    for k in range(k0, periods):
        again = resume and k == k0
        if not again:
            sense_period(k, steps0, n, dt, sense, inputs, hist, packets, loop)
            pk, r = packets[k], inputs[k]
            pid_load(io, 1.0, pk[P_T], pk[P_DEPTH], pk[P_DEPTH_RATE], pk[P_PITCH], pk[P_PITCH_RATE], r[I_REF],
                     r[I_REF + 2], r[I_REF + 1], r[I_REF + 3], loop[L_SAT_Z], loop[L_SAT_THETA])
            pid_step(cp, cs, io)
        if not plant_period(k, cs[OUTPUT], cs[AXIS_SIZE + OUTPUT], work, pp, geo, lay, n, dt, steps0, buoy,
                            impacts, hist, first, pio, loop, truth, drive, again):
            return k
        keep_state(states, k, cs)
    return periods


@entry(_RUN_SIGNATURE)
def nasf_run(cp: np.ndarray, cs: np.ndarray, cl: np.ndarray, ca: np.ndarray, cq: np.ndarray, sense: np.ndarray, work: np.ndarray, pp: np.ndarray, geo: np.ndarray,
             lay: np.ndarray, n: int, dt: float, steps0: int, buoy: np.ndarray, impacts: np.ndarray,
             hist: np.ndarray, inputs: np.ndarray, pio: np.ndarray, loop: np.ndarray, packets: np.ndarray,
             truth: np.ndarray, drive: np.ndarray, states: np.ndarray) -> int:
    """:func:`pid_run` for the NASF (:func:`~acrov_core.controllers.nasf.nasf_step`): the same arguments."""
    io = np.zeros(NASF_IO_SIZE)
    periods: int = inputs.shape[0]
    k0 = int(loop[L_K0])
    resume = loop[L_RESUME] != 0.0
    first = hist.shape[0] - periods * n
    for k in range(k0, periods):
        again = resume and k == k0
        if not again:
            sense_period(k, steps0, n, dt, sense, inputs, hist, packets, loop)
            pk, r = packets[k], inputs[k]
            nasf_load(io, 1.0, pk[P_DEPTH], pk[P_PITCH], pk[P_ROLL], pk[P_DEPTH_RATE], pk[P_PITCH_RATE],
                      pk[P_ROLL_RATE], r[I_REF], r[I_REF + 1], r[I_REF + 2], r[I_REF + 3], r[I_REF + 4],
                      r[I_REF + 5], loop[L_SAT_Z], loop[L_SAT_THETA])
            nasf_step(cp, cs, io)
        if not plant_period(k, cs[NASF_OUTPUT], cs[NASF_OUTPUT + 1], work, pp, geo, lay, n, dt, steps0, buoy,
                            impacts, hist, first, pio, loop, truth, drive, again):
            return k
        keep_state(states, k, cs)
    return periods


@kernel
def l1_augmentation(kind: int, ca: np.ndarray, ap: np.ndarray, aio: np.ndarray, pk: np.ndarray, r: np.ndarray,
                    cp: np.ndarray, loop: np.ndarray) -> None:
    """u_p of the L1 variant ``kind`` into ``cp[O_UP:O_UP + 2]``, its ``T_AUX`` terms into ``cp``'s terms.

    0: none (``L1Family.augmentation``); 1: ``l1_ext_pid``'s PID (``PIDAugmentedL1.augmentation``,
    its channels ``ca``, its parameters ``ap``); 2: ``l1_ext_np``'s nonlinear P (eq. 6.3, ``ap`` its
    gains per axis, alpha and the delta fraction); 3: ``l1_ext_sat``'s (``L1ExtSatController.augmentation``:
    its state ``ca``, its parameters ``ap``, the axes limited last period from ``loop``; its pitch
    reserve into the depth-first fit's ``O_RESERVE``). ``pk`` the packet, ``r`` the period's inputs.
    """
    t = O_TERMS
    e_z, e_t = pk[P_DEPTH] - r[I_REF], pk[P_PITCH] - r[I_REF + 1]  # l1_extended._errors: e = y - r
    if kind == 1 or kind == 3:
        aio[0], aio[1] = e_z, e_t
        aio[2], aio[3] = pk[P_DEPTH_RATE] - r[I_REF + 2], pk[P_PITCH_RATE] - r[I_REF + 3]
        if kind == 1:
            pid_augmentation_step(ca, ap, aio)
        else:
            # L1Family.axis_limited: shaped here or cut by the allocation, last period
            aio[AUG_LIMITED] = 1.0 if loop[L_SHAPED_Z] != 0.0 or loop[L_SAT_Z] != 0.0 else 0.0
            aio[AUG_LIMITED + 1] = 1.0 if loop[L_SHAPED_THETA] != 0.0 or loop[L_SAT_THETA] != 0.0 else 0.0
            aio[AUG_REF], aio[AUG_REF + 1], aio[AUG_REF + 2], aio[AUG_REF + 3] = (r[I_REF], r[I_REF + 1], r[I_REF + 2],
                                                                                  r[I_REF + 4])
            aio[AUG_U_A] = cp[t + T_U_A]
            aio[AUG_U_L1] = cp[t + T_U_M] + cp[t + T_U_A]  # L1Family.step's u_l1 = u_m + u_a
            aio[AUG_U_L1 + 1] = cp[t + T_U_M + 1] + cp[t + T_U_A + 1]
            saturated_augmentation_step(ca, ap, aio, cp)
            if cp[O_FIT] != FIT_NONE:  # L1Family._set_fit: the fit keeps this period's reserve
                cp[O_RESERVE] = ca[AUG_RESERVE]
        cp[O_UP], cp[O_UP + 1] = aio[AUG_U_P], aio[AUG_U_P + 1]
        cp[t + T_AUX], cp[t + T_AUX + 1] = ca[INTEGRAL], ca[AXIS_SIZE + INTEGRAL]
    elif kind == 2:
        dz = np_delta(r[I_REF], ap[7], ap[2])
        dt = np_delta(r[I_REF + 1], ap[7], ap[5])
        cp[O_UP], cp[O_UP + 1] = -nonlinear_p(e_z, ap[0], ap[1], ap[6], dz), -nonlinear_p(e_t, ap[3], ap[4], ap[6], dt)
        cp[t + T_AUX], cp[t + T_AUX + 1] = dz, dt
    else:
        cp[O_UP], cp[O_UP + 1] = 0.0, 0.0
    cp[t + T_U_P], cp[t + T_U_P + 1] = cp[O_UP], cp[O_UP + 1]


@entry(_RUN_SIGNATURE)
def l1_run(cp: np.ndarray, cs: np.ndarray, cl: np.ndarray, ca: np.ndarray, cq: np.ndarray, sense: np.ndarray,
           work: np.ndarray, pp: np.ndarray, geo: np.ndarray, lay: np.ndarray, n: int, dt: float, steps0: int,
           buoy: np.ndarray, impacts: np.ndarray, hist: np.ndarray, inputs: np.ndarray, pio: np.ndarray,
           loop: np.ndarray, packets: np.ndarray, truth: np.ndarray, drive: np.ndarray, states: np.ndarray) -> int:
    """:func:`pid_run` for the L1 family (:class:`~acrov_core.controllers.l1.family.L1Family`, every variant).

    ``cp`` is :func:`~acrov_core.controllers.l1.family.l1_family_output`'s vector (the held output,
    the step's inputs and the terms in it), ``cs`` the law's buffer, ``cl`` its layout, ``ca`` the
    augmentation's state and ``cq`` its kind then its parameters (:func:`l1_augmentation`); each row
    of ``states`` is the buffer, then the terms (``TERMS_SIZE``), then the augmentation's state.
    ``loop[L_USABLE]`` is left at the last usable period (-1: none).
    """
    io = cp[O_IO:O_IO + L1_IO_SIZE]  # the controller's inputs of its last step (a view: left as the steps leave it)
    kind = int(cq[0])
    ap = cq[1:].copy()
    aio = np.zeros(AUG_IO_SIZE)
    periods: int = inputs.shape[0]
    k0 = int(loop[L_K0])
    resume = loop[L_RESUME] != 0.0
    first = hist.shape[0] - periods * n
    size = cs.shape[0]
    for k in range(k0, periods):
        again = resume and k == k0
        if not again:
            sense_period(k, steps0, n, dt, sense, inputs, hist, packets, loop)
            pk, r = packets[k], inputs[k]
            usable = True  # design.sample_is_usable (the packet is valid) and reference_is_usable
            for v in (pk[P_DEPTH], pk[P_PITCH], pk[P_ROLL], pk[P_DEPTH_RATE], pk[P_PITCH_RATE], r[I_REF],
                      r[I_REF + 1], r[I_REF + 2], r[I_REF + 3], r[I_REF + 4], r[I_REF + 5]):
                usable = usable and math.isfinite(v)
            if not usable:
                io[0] = 0.0  # the output holds; the predictor runs open loop
                l1_family_step(cs, cl, io)
            else:
                l1_load(io, pk[P_DEPTH], pk[P_PITCH], pk[P_DEPTH_RATE], pk[P_PITCH_RATE], pk[P_ROLL], r[I_REF],
                        r[I_REF + 1])
                l1_family_step(cs, cl, io)
                loop[L_USABLE] = k
                l1_terms_into(cs, cl, cp)
                l1_augmentation(kind, ca, ap, aio, pk, r, cp, loop)
                cp[O_ROLL], cp[O_PITCH] = pk[P_ROLL], pk[P_PITCH]
                l1_family_output(cs, cl, cp)
                if cp[O_FINITE] != 0.0:
                    cp[O_OUTPUT], cp[O_OUTPUT + 1] = cp[O_TAU], cp[O_TAU + 1]
                    if cp[O_FIT] != 0.0:
                        loop[L_SHAPED_Z], loop[L_SHAPED_THETA] = cp[O_SHAPED], cp[O_SHAPED + 1]
                    l1_pend(cs, cl, cp[O_OUTPUT], cp[O_OUTPUT + 1])
        if not plant_period(k, cp[O_OUTPUT], cp[O_OUTPUT + 1], work, pp, geo, lay, n, dt, steps0, buoy, impacts,
                            hist, first, pio, loop, truth, drive, again):
            return k
        l1_feedback(cs, cl, drive[k, D_APPLIED], drive[k, D_APPLIED + 1])
        keep_state(states, k, cs)
        for i in range(TERMS_SIZE):
            states[k, size + i] = cp[O_TERMS + i]
        for i in range(ca.shape[0]):
            states[k, size + TERMS_SIZE + i] = ca[i]
    return periods
