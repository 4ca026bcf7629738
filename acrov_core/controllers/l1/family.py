"""The L1 adaptive depth-pitch loop (ch. 5.5) for any gains derived from :class:`L1Gains`, and the thesis' L1.

One period is one kernel, :func:`l1_family_step` (the predictor's catch-up over the period that
ended, the adaptation, the filtered law and u_m, on the law's buffer); the augmentation of the
extended variants (their own kernels, :mod:`..l1_extended`), then the mapping to the body frame and
the depth-first shaping, :func:`l1_family_output`.
"""

from __future__ import annotations

import math
from typing import ClassVar, TypeVar

import numpy as np

from acrov_core.plant.heave_pitch_reach import heave_pitch_reach, reach_fit_depth_first, reach_interval
from ...signals import Reference, SensorSample, Wrench
from ..base import Axis, AuthorityTerm, Controller, DepthLaw, Estimate
from ..kernel import entry, kernel, py_max
from acrov_core.plant.kinematics import reduced_J_inv
from acrov_core.plant.vertical_pair import pair_fit_depth_first
from .design import L1Gains, VehicleDesign, body_to_earth, earth_from_body, measured_state, \
    reference_is_usable, sample_is_usable
from .law import L1Law, command, observe, propagate, reset_law
from .layout import ETA, FAMILY, HELD, KM, M, N, P, PHI, U_A, UNBIASED, W, X_HAT
from .linear_algebra import product, put_matrix
from .linearisation import AxisFeedback, L1Linearisation, LinearAugmentation, gradient_depth_fraction

__all__ = ["L1G", "L1Family", "L1Controller", "l1_family_step", "l1_load", "l1_family_output", "l1_pend",
           "l1_feedback", "l1_terms_into", "IO_SIZE", "TERMS_SIZE", "OUT_SIZE", "O_UP", "O_ROLL", "O_PITCH", "O_FIT",
           "O_LIMIT", "O_L1", "O_RESERVE", "O_TAU", "O_FINITE", "O_SHAPED", "O_OUTPUT", "O_IO", "O_TERMS", "O_POLY",
           "FIT_NONE", "FIT_PAIR", "FIT_POLYGON",
           "T_U_A", "T_U_M", "T_U_P", "T_AUX"]

L1G = TypeVar("L1G", bound=L1Gains)

# The family's state in the law's buffer (at FAMILY): whether a usable X came, whether an applied
# wrench waits to be propagated and that wrench, the attitude and u_m of the period it was
# computed in, omega, the last usable X.
_HAS_X, _HAS_PENDING, _PENDING, _ATTITUDE, _U_M, _OMEGA, _X = 0, 1, 2, 4, 6, 8, 9
_FAMILY_SIZE = 13
# The kernel's inputs: usable, X (measured_state's order), roll and pitch, the reference (depth, pitch).
_USABLE, _IO_X, _IO_ROLL, _IO_PITCH, _IO_R = 0, 1, 5, 6, 7
_IO_SIZE = 9
IO_SIZE = _IO_SIZE
# l1_family_output's vector. In: u_p (earth frame), the packet's roll and pitch, the shaping (1.0: the
# vertical pair's depth first, 0.0: none here), the pair's limit [N] and lever arm L1 [m], the pitch
# reserve [N m]. Out: the body wrench, whether it is finite, which axes the shaping cut; then for a
# compiled loop the output held between periods (Wrench(output) in Python), a copy of the step's
# inputs (an unusable period propagates on the last usable X in them) and the terms (T_*).
O_UP, O_ROLL, O_PITCH, O_FIT, O_LIMIT, O_L1, O_RESERVE, O_TAU, O_FINITE, O_SHAPED, O_OUTPUT, O_IO = (
    0, 2, 3, 4, 5, 6, 7, 8, 10, 11, 13, 15)
O_TERMS = O_IO + _IO_SIZE
#: The terms internal_state reports beside the law's buffer, which a loop keeps per period: u_a,
#: u_m, u_p (changed in usable periods only) and two of the augmentation's own (T_AUX).
T_U_A, T_U_M, T_U_P, T_AUX = 0, 2, 4, 6
TERMS_SIZE = 8
OUT_SIZE = O_TERMS + TERMS_SIZE
#: A general geometry's polygon after them (O_FIT 2.0): its edge count, then a and b of each edge.
O_POLY = OUT_SIZE
#: O_FIT's shapings.
FIT_NONE, FIT_PAIR, FIT_POLYGON = 0.0, 1.0, 2.0

kernel(reach_interval)  # the depth-first fits (plant/), compiled with the output from their own source
kernel(reach_fit_depth_first)
kernel(pair_fit_depth_first)


@kernel
def l1_load(io: np.ndarray, depth_m: float, pitch_rad: float, depth_rate_mps: float, pitch_rate_radps: float,
            roll_rad: float, ref_depth_m: float, ref_pitch_rad: float) -> None:
    """:meth:`L1Family.step`'s inputs of a usable period into ``io`` (X in measured_state's order, the attitude, r)."""
    io[_USABLE], io[_IO_X], io[_IO_X + 1], io[_IO_X + 2], io[_IO_X + 3] = (
        1.0, depth_m, pitch_rad, depth_rate_mps, pitch_rate_radps)
    io[_IO_ROLL], io[_IO_PITCH], io[_IO_R], io[_IO_R + 1] = roll_rad, pitch_rad, ref_depth_m, ref_pitch_rad


@kernel
def l1_pend(buf: np.ndarray, lay: np.ndarray, tau_z_n: float, tau_theta_nm: float) -> None:
    """The wrench of the period now running: the predictor takes it at the next sample."""
    f = lay[FAMILY]
    buf[f + _HAS_PENDING], buf[f + _PENDING], buf[f + _PENDING + 1] = 1.0, tau_z_n, tau_theta_nm


@kernel
def l1_feedback(buf: np.ndarray, lay: np.ndarray, tau_z_n: float, tau_theta_nm: float) -> None:
    """:meth:`L1Family.feedback`'s part in the law: the applied wrench is pending once a usable X came."""
    if buf[lay[FAMILY] + _HAS_X] != 0.0:
        l1_pend(buf, lay, tau_z_n, tau_theta_nm)


@kernel
def l1_terms_into(buf: np.ndarray, lay: np.ndarray, o: np.ndarray) -> None:
    """This period's u_a and u_m (earth frame) into ``o``'s terms (after :func:`l1_family_step`)."""
    f, ua, t = lay[FAMILY], lay[U_A], O_TERMS
    o[t + T_U_A], o[t + T_U_A + 1] = buf[ua], buf[ua + 1]
    o[t + T_U_M], o[t + T_U_M + 1] = buf[f + _U_M], buf[f + _U_M + 1]


@entry("void(float64[::1], int64[::1], float64[::1])")
def l1_family_output(buf: np.ndarray, lay: np.ndarray, o: np.ndarray) -> None:
    """After :func:`l1_family_step`: u_m + u_a + u_p in the body frame (eq. 5.31, J^T), then the depth-first fit.

    The fit (``o[O_FIT]``): the vertical pair's (FIT_PAIR,
    :func:`~acrov_core.plant.vertical_pair.pair_fit_depth_first`, what ``VerticalPair.fit_depth_first``
    calls), or a general geometry's polygon's (FIT_POLYGON, :func:`~acrov_core.plant.heave_pitch_reach.reach_fit_depth_first`
    on the half-planes at ``O_POLY``).
    """
    f, ua = lay[FAMILY], lay[U_A]
    u_l1_z, u_l1_t = buf[f + _U_M] + buf[ua], buf[f + _U_M + 1] + buf[ua + 1]
    j_z, j_theta = reduced_J_inv(o[O_ROLL], o[O_PITCH])   # design.earth_to_body
    tau_z, tau_t = j_z * (u_l1_z + o[O_UP]), j_theta * (u_l1_t + o[O_UP + 1])
    finite = math.isfinite(tau_z) and math.isfinite(tau_t)
    o[O_FINITE] = 1.0 if finite else 0.0
    o[O_SHAPED], o[O_SHAPED + 1] = 0.0, 0.0
    if finite and o[O_FIT] == FIT_POLYGON:
        m = int(o[O_POLY])
        fit = np.empty(4)
        reach_fit_depth_first(o[O_POLY + 1:O_POLY + 1 + m], o[O_POLY + 1 + m:O_POLY + 1 + 2 * m], tau_z, tau_t,
                              o[O_RESERVE], fit)
        tau_z, tau_t = fit[0], fit[1]
        o[O_SHAPED], o[O_SHAPED + 1] = fit[2], fit[3]
    elif finite and o[O_FIT] == FIT_PAIR:
        fit = np.empty(6)
        pair_fit_depth_first(o[O_LIMIT], o[O_L1], tau_z, tau_t, o[O_RESERVE], fit)
        tau_z, tau_t = fit[0], fit[1]
        o[O_SHAPED], o[O_SHAPED + 1] = fit[4], fit[5]
    o[O_TAU], o[O_TAU + 1] = tau_z, tau_t


@kernel
def _known_input(buf: np.ndarray, f: int, out: np.ndarray) -> None:
    """The predictor's matched known input omega (u - u_m), u the pending wrench in the earth frame.

    With the attitude and u_m of the period the wrench was computed in (they change at the next
    usable sample, after the predictor has propagated).
    """
    u_z, u_theta = earth_from_body(buf[f + _PENDING], buf[f + _PENDING + 1], buf[f + _ATTITUDE],
                                   buf[f + _ATTITUDE + 1])
    omega = buf[f + _OMEGA]
    out[0] = omega * (u_z - buf[f + _U_M])
    out[1] = omega * (u_theta - buf[f + _U_M + 1])


@kernel
def _regressor(lay: np.ndarray, x: np.ndarray, phi: np.ndarray) -> None:
    """The gradient law's regressor [||X||_inf, 1] (eq. 5.24); the piecewise law ignores it: [0, 1]."""
    biggest = 0.0
    if lay[HELD] < 0:
        biggest = abs(x[0])
        for k in range(1, x.shape[0]):
            biggest = py_max(biggest, abs(x[k]))
    phi[0], phi[1] = biggest, 1.0


@entry("void(float64[::1], int64[::1], float64[::1])")
def l1_family_step(buf: np.ndarray, lay: np.ndarray, io: np.ndarray) -> None:
    """One period of the L1 law: catch up, adapt, command; u_a at ``U_A``, u_m in the family's state.

    An unusable sample (``io[0] == 0``) only runs the predictor open loop on the held input.
    """
    f, n, m, p = lay[FAMILY], lay[N], lay[M], lay[P]
    known = np.empty(m)
    phi = np.empty(p)
    x = io[_IO_X:_IO_X + n]
    if io[_USABLE] == 0.0:
        if buf[f + _HAS_X] != 0.0 and buf[f + _HAS_PENDING] != 0.0:
            _known_input(buf, f, known)
            propagate(buf, lay, known, x, False, buf[lay[PHI]:lay[PHI] + p])
        return
    if buf[f + _HAS_X] == 0.0:
        reset_law(buf, lay, x)
    else:
        if buf[f + _HAS_PENDING] != 0.0:   # the period that just ended, its input known since feedback
            _known_input(buf, f, known)
            _regressor(lay, x, phi)
            propagate(buf, lay, known, x, True, phi)
        buf[f + _HAS_PENDING] = 0.0
    buf[f + _HAS_X] = 1.0
    buf[f + _X:f + _X + n] = x
    buf[f + _ATTITUDE], buf[f + _ATTITUDE + 1] = io[_IO_ROLL], io[_IO_PITCH]
    _regressor(lay, x, phi)
    observe(buf, lay, x, phi)
    command(buf, lay, io[_IO_R:_IO_R + m])
    u_m = np.empty(m)
    product(buf, lay[KM], lay[KM + 1], m, n, x, u_m)    # u_m = -k_m X
    buf[f + _U_M], buf[f + _U_M + 1] = u_m[0], u_m[1]


class L1Family(Controller[L1G]):
    """The L1 adaptive depth-pitch loop (ch. 5.5) for any gains model derived from :class:`L1Gains`.

    :class:`L1Controller` runs it with :class:`L1Gains`; the extended variants
    (:mod:`.l1_extended`) add an augmentation u_p outside the filter by overriding
    :meth:`augmentation` (and describe it to the gain check through
    :meth:`augmentation_feedback` and :meth:`augmentation_authority`).
    """

    estimates: ClassVar[tuple[Estimate, ...]] = (Estimate("l1_sigma_hat_depth_n", "sigma_hat z", "N"),
                                                 Estimate("l1_sigma_hat_pitch_nm", "sigma_hat theta", "N m"))

    # --- what the tools read -------------------------------------------------------------
    @classmethod
    def augmentation_feedback(cls, gains: L1G, axis: Axis) -> LinearAugmentation | None:
        """The augmentation linearised on one axis for the fixed-gain loop; None (plain L1): no u_p."""
        return None

    @classmethod
    def fixed_gain_feedback(cls, gains: L1G, axis: Axis) -> AxisFeedback:
        """``u_m + u_p`` on one axis with the adaptation frozen (u_m's rate term unfiltered, as in :meth:`step`)."""
        depth = axis == "depth"
        km_p = float(gains.depth_km_p if depth else gains.pitch_km_p)
        km_d = float(gains.depth_km_d if depth else gains.pitch_km_d)
        aug = cls.augmentation_feedback(gains, axis) or LinearAugmentation(0.0, 0.0, 0.0, 0.0, "none (u_m only)")
        return AxisFeedback(axis=axis, kp=km_p + aug.kp, ki=aug.ki, kd_filtered=aug.kd, kd_raw=km_d,
                            derivative_filter_s=aug.derivative_filter_s, augmentation=aug.how)

    @classmethod
    def linearisation(cls, gains: L1G) -> L1Linearisation:
        """The design these gains set and its fixed-gain loops (checked when there is an augmentation)."""
        return L1Linearisation(gains=gains, depth=cls.fixed_gain_feedback(gains, "depth"),
                               pitch=cls.fixed_gain_feedback(gains, "pitch"),
                               augmented=cls.augmentation_feedback(gains, "depth") is not None)

    @classmethod
    def augmentation_authority(cls, gains: L1G, error_m: float, horizon_s: float) -> tuple[AuthorityTerm, ...]:
        """The augmentation's thrust for a constant depth error ``error_m`` [m]; plain L1: none."""
        return ()

    @classmethod
    def depth_authority_terms(cls, gains: L1G, *, error_m: float, horizon_s: float,
                              floats_up: bool) -> DepthLaw:
        """``depth_km_p e`` (u_m with k_g r) + u_p + the adaptation at its bound, ``depth_bound_n / omega``.

        ``u = u_m + u_a + u_p`` with ``omega u_a = k_g r - sigma_hat`` at the filter's equilibrium and
        ``k_g = km_p`` on depth, so a constant error e gets ``km_p e - sigma_hat / omega + u_p``. The
        adaptation estimates the uncertainty (the floatability first), not the error: what it can
        supply is its projection bound, which the piecewise law reaches within one period (it
        explains the last period exactly); the gradient law's share within the horizon is
        :func:`gradient_depth_fraction`.
        """
        terms = [AuthorityTerm("u_m", gains.depth_km_p * error_m, ("depth_km_p",)),
                 *cls.augmentation_authority(gains, error_m, horizon_s)]
        reach = gains.depth_bound_n / gains.omega
        if gains.adaptation == "gradient":
            fraction = gradient_depth_fraction(gains, horizon_s)
            terms.append(AuthorityTerm(f"sigma_hat (gradient, {100 * fraction:.3g} % of its bound in {horizon_s:g} s)",
                                       reach * fraction, ("depth_bound_n", "depth_gamma")))
        else:
            terms.append(AuthorityTerm("sigma_hat at its bound", reach, ("depth_bound_n",)))
        return DepthLaw(tuple(terms))

    # --- construction ------------------------------------------------------------------
    def _build(self) -> None:
        g = self.gains
        self.design = VehicleDesign.from_gains(g)
        bound = np.array([[g.depth_bound_n, g.pitch_bound_nm]] * 2)
        self.law = L1Law(
            am=self.design.am, bm=self.design.bm, c=self.design.c, dt_s=self.context.period_s,
            k=np.array([g.depth_k, g.pitch_k]), omega=np.array([g.omega, g.omega]), law=g.adaptation,
            gamma=np.array([[g.depth_gamma, g.pitch_gamma]] * 2), bound=bound, epsilon=g.epsilon,
            n_regressors=2, substeps=g.substeps if g.adaptation == "gradient" else 1,
        )
        buffer = self.law.buffer
        put_matrix(buffer, KM, -self.design.km)
        state = np.zeros(_FAMILY_SIZE)
        state[_OMEGA] = g.omega
        buffer.put(FAMILY, state)
        buffer.seal()
        self._buf, self._lay = buffer.buf, buffer.layout
        self._family = buffer.view(FAMILY)
        self._u_a_view = self.law.filter.state
        self._io = np.zeros(_IO_SIZE)
        thrusters = self.context.thrusters
        self.pair = thrusters.vertical_pair()
        #: A general geometry's heave-pitch polygon (None: the AC-ROV, whose pair's diamond it is).
        self.reach = None if thrusters.units is None else heave_pitch_reach(thrusters.units)
        edges = np.zeros(0) if self.reach is None else np.concatenate(self.reach.half_planes)
        self._out = np.zeros(OUT_SIZE + 1 + edges.size)
        self._out[O_LIMIT], self._out[O_L1] = self.pair.limit_n, self.pair.l1_m
        self._out[O_POLY] = edges.size // 2
        self._out[O_POLY + 1:] = edges

    def reset(self) -> None:
        self._build()
        self.output = Wrench(0.0, 0.0)
        # This period's terms as floats (read by the augmentations and the recorder).
        self._u_m = [0.0, 0.0]
        self._u_a = [0.0, 0.0]
        self._u_p = [0.0, 0.0]
        self._shaped = (False, False)
        self.reset_augmentation()

    # --- augmentation hooks (plain L1: none) -------------------------------------------
    def reset_augmentation(self) -> None:
        """Forget the augmentation's state."""

    def augmentation(self, sample: SensorSample, reference: Reference, u_l1: list[float]) -> list[float]:
        """u_p in the earth frame [N, N m] as two floats; ``u_l1`` is u_m + u_a (floats). Plain L1: zero."""
        return [0.0, 0.0]

    def engage_augmentation(self, sample: SensorSample, reference: Reference) -> np.ndarray:
        """Prepare the augmentation for a bumpless start; returns its first output."""
        return np.zeros(2)

    def augmentation_state(self) -> dict[str, float]:
        return {}

    @property
    def u_m(self) -> np.ndarray:
        """This period's u_m = -k_m X, earth frame (2,) [N, N m]."""
        return np.array(self._u_m)

    @property
    def u_a(self) -> np.ndarray:
        """This period's adaptive term u_a, the filter's output (2,) [N, N m]."""
        return np.array(self._u_a)

    @property
    def u_p(self) -> np.ndarray:
        """This period's augmentation u_p (2,) [N, N m] (zero for plain L1)."""
        return np.array(self._u_p)

    @property
    def known_input(self) -> np.ndarray | None:
        """The matched known input the predictor takes over the period now running (None before one)."""
        if self._family[_HAS_PENDING] == 0.0:
            return None
        out = np.empty(2)
        _known_input(self._buf, int(self._lay[FAMILY]), out)
        return out

    @property
    def _x(self) -> list[float] | None:
        """The last usable X (None before one)."""
        family = self._family
        return None if family[_HAS_X] == 0.0 else family[_X:_X + 4].tolist()

    @property
    def _attitude(self) -> tuple[float, float]:
        """(roll, pitch) [rad] of the last usable sample."""
        roll, pitch = self._family[_ATTITUDE:_ATTITUDE + 2].tolist()
        return roll, pitch

    # --- the loop ------------------------------------------------------------------------
    def step(self, sample: SensorSample, reference: Reference) -> Wrench:
        io = self._io
        if not (sample_is_usable(sample) and reference_is_usable(reference)):
            # Hold the output; the predictor keeps running open loop on the held input.
            io[_USABLE] = 0.0
            self._k.l1_family_step(self._buf, self._lay, io)
            return self.output
        io[:] = (1.0, sample.depth_m, sample.pitch_rad, sample.depth_rate_mps, sample.pitch_rate_radps,
                 sample.roll_rad, sample.pitch_rad, reference.depth_m, reference.pitch_rad)
        self._k.l1_family_step(self._buf, self._lay, io)
        self._last_reference = reference
        self._u_a = u_a = self._u_a_view.tolist()
        self._u_m = u_m = self._family[_U_M:_U_M + 2].tolist()
        u_l1 = [u_m[0] + u_a[0], u_m[1] + u_a[1]]
        self._u_p = u_p = self.augmentation(sample, reference, u_l1)
        o = self._out
        o[O_UP], o[O_UP + 1], o[O_ROLL], o[O_PITCH] = u_p[0], u_p[1], sample.roll_rad, sample.pitch_rad
        shaping = self._set_fit(o)
        self._k.l1_family_output(self._buf, self._lay, o)
        if o[O_FINITE] == 0.0:
            return self.output
        tau_z, tau_t = o[O_TAU:O_TAU + 2].tolist()
        if shaping:
            self._shaped = (o[O_SHAPED] != 0.0, o[O_SHAPED + 1] != 0.0)
        self.output = Wrench(tau_z, tau_t)
        self._pend(self.output)
        return self.output

    def _set_fit(self, o: np.ndarray) -> bool:
        """:func:`l1_family_output`'s depth-first shaping in ``o`` (the pair's or the polygon's, with the pitch
        reserve now), and whether there is one.

        Depth precision is the assistant's job (a dam scan at constant depth); when the thrusters
        cannot give both, the pitch moment yields (as SaturationPriority.depth).
        """
        if not self.gains.depth_priority:
            o[O_FIT], o[O_RESERVE] = FIT_NONE, 0.0
            return False
        o[O_FIT] = FIT_PAIR if self.reach is None else FIT_POLYGON
        o[O_RESERVE] = self.pitch_reserve_nm
        return True

    def _pend(self, applied: Wrench) -> None:
        """``applied`` is the wrench of the period now running: the predictor takes it at the next sample."""
        l1_pend(self._buf, self._lay, applied.tau_z_n, applied.tau_theta_nm)

    @property
    def pitch_reserve_nm(self) -> float:
        """Pitch moment [N m] the depth-first shaping keeps for the pitch (0: heave first, no reserve)."""
        return 0.0

    @property
    def axis_limited(self) -> tuple[bool, bool]:
        """(depth, pitch): the last command was shaped here or clipped by the allocation."""
        return (self._shaped[0] or self._saturated[0], self._shaped[1] or self._saturated[1])

    def feedback(self, applied: Wrench, saturated: tuple[bool, bool]) -> None:
        super().feedback(applied, saturated)
        l1_feedback(self._buf, self._lay, applied.tau_z_n, applied.tau_theta_nm)

    # --- a compiled loop's access (acrov_core.closed_loop.compiled_loop) ---------------------
    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The output kernel's vector (the held output, the step's inputs and the terms copied in), the law's
        buffer, its layout."""
        o = self._out
        o[O_OUTPUT], o[O_OUTPUT + 1] = self.output.tau_z_n, self.output.tau_theta_nm
        o[O_IO:O_IO + _IO_SIZE] = self._io
        t = O_TERMS
        o[t + T_U_A:t + T_U_A + 2], o[t + T_U_M:t + T_U_M + 2], o[t + T_U_P:t + T_U_P + 2] = self._u_a, self._u_m, \
            self._u_p
        o[t + T_AUX:t + T_AUX + 2] = self.augmentation_aux()
        self._set_fit(o)
        return o, self._buf, self._lay

    def loop_augmentation(self) -> tuple[int, np.ndarray, np.ndarray]:
        """The augmentation as a compiled loop runs it: its kind (0: none), its state and its parameters."""
        return 0, np.zeros(0), np.zeros(0)

    def augmentation_aux(self) -> tuple[float, float]:
        """The augmentation's two values a loop keeps per period (``T_AUX``; plain L1: none)."""
        return 0.0, 0.0

    def resume_augmentation(self, aux: list[float]) -> None:
        """Take over the augmentation's ``T_AUX`` values a loop left (plain L1: nothing)."""

    def augmentation_columns(self, terms: np.ndarray, aug: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`augmentation_state` of each period from its terms rows and its augmentation state's
        (:meth:`loop_augmentation`'s array after the period; plain L1: none)."""
        return {}

    def resume_after(self, out: np.ndarray, reference: Reference | None, shaped: tuple[bool, bool]) -> None:
        """Take over what a loop left: the output and inputs; from its last usable period (``reference`` None:
        there was none, nothing else changes) the reference, the terms, the shaping."""
        self.output = Wrench(float(out[O_OUTPUT]), float(out[O_OUTPUT + 1]))
        self._io[:] = out[O_IO:O_IO + _IO_SIZE]
        terms = out[O_TERMS:O_TERMS + TERMS_SIZE].tolist()
        self.resume_augmentation(terms[T_AUX:T_AUX + 2])
        if reference is None:
            return
        self._last_reference = reference
        self._u_a, self._u_m, self._u_p = terms[T_U_A:T_U_A + 2], terms[T_U_M:T_U_M + 2], terms[T_U_P:T_U_P + 2]
        self._shaped = shaped

    def internal_columns(self, states: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`internal_state` of each period from its rows: the law's buffer, the :data:`TERMS_SIZE` terms,
        then the augmentation's state (:meth:`loop_augmentation`)."""
        law, lay = self.law, self._lay
        size = self._buf.shape[0]

        def at(start: int | np.integer, width: int = 2) -> list[np.ndarray]:
            return [states[:, int(start) + i].copy() for i in range(width)]

        m = law.bm.shape[1]
        zeros = [np.zeros(len(states)), np.zeros(len(states))]
        th = at(lay[W]) if law.gradient is not None else zeros
        sg = at(lay[UNBIASED]) if law.piecewise is not None else at(lay[W] + (law.n_regressors - 1) * m)
        eta, x_hat = at(lay[ETA]), at(lay[X_HAT])
        u_a, u_m = at(size + T_U_A), at(size + T_U_M)
        names = ("l1_theta_hat", th), ("l1_sigma_hat", sg), ("l1_eta_hat", eta), ("l1_u_a", u_a), ("l1_u_m", u_m)
        out = {}
        for name, (z, t) in names:
            out[f"{name}_depth_n"], out[f"{name}_pitch_nm"] = z, t
        out["l1_predicted_depth_m"], out["l1_predicted_pitch_rad"] = x_hat
        out.update(self.augmentation_columns(states[:, size:size + TERMS_SIZE], states[:, size + TERMS_SIZE:]))
        return out

    def engage(self, sample: SensorSample, current_output: Wrench, reference: Reference | None = None) -> None:
        """Bumpless take-over: X_hat = X, and the filter and sigma_hat at the equilibrium that
        reproduces ``current_output`` (so the next output equals it)."""
        self.reset()
        ref = reference or Reference.hold(sample.depth_m, sample.pitch_rad)
        self.output = current_output
        if not (sample_is_usable(sample) and reference_is_usable(ref)):
            return
        x = measured_state(sample)
        self.law.reset(x)
        family = self._family
        family[_HAS_X] = 1.0
        family[_X:_X + 4] = x
        family[_ATTITUDE], family[_ATTITUDE + 1] = sample.roll_rad, sample.pitch_rad
        u_p0 = self.engage_augmentation(sample, ref)
        u_earth = body_to_earth(current_output, sample.roll_rad, sample.pitch_rad)
        u_m = -self.design.km @ x
        u_a = u_earth - u_m - u_p0
        omega = self.law.filter.omega
        kg_r = self.law.kg @ np.array([ref.depth_m, ref.pitch_rad])
        sigma = kg_r - omega * u_a          # filter equilibrium: omega u_a = k_g r - eta_hat
        self.law.filter.reset(u_a)
        if self.law.piecewise is not None:
            # The piecewise law recomputes sigma from x_tilde: shift the predictor so that its
            # error at the next sample yields this sigma (x_tilde = gain^+ sigma).
            self.law.piecewise.reset(sigma)
            self.law.predictor.reset(x + self.law.piecewise.error_for(self.law.piecewise.uncertainty))
        else:
            gradient = self.law.gradient_law()
            w0 = np.zeros_like(gradient.w)
            w0[-1] = sigma
            gradient.reset(w0)
            self.law.eta_hat = gradient.eta(np.array([np.max(np.abs(x)), 1.0]))
        family[_HAS_PENDING] = 0.0

    def _on_gains_changed(self, old: L1G, new: L1G) -> None:
        # The matrices depend on the gains: rebuild, then re-engage on the last state so the
        # output stays continuous.
        x = self._x
        if x is None:
            self._gains = new
            self._build()
            return
        output, att = self.output, self._attitude
        self._gains = new
        sample = SensorSample(t_s=0.0, depth_m=float(x[0]), roll_rad=att[0], pitch_rad=float(x[1]), yaw_rad=0.0,
                              depth_rate_mps=float(x[2]), roll_rate_radps=0.0, pitch_rate_radps=float(x[3]),
                              yaw_rate_radps=0.0)
        self.engage(sample, output, self._last_reference)

    _last_reference: Reference | None = None

    def internal_state(self) -> dict[str, float]:
        # Read every period by the recorder: the law's own arrays, each as floats once.
        law = self.law
        th = law.theta_hat[0].tolist() if law.gradient is not None else [0.0, 0.0]
        sg = law.piecewise.unbiased.tolist() if law.piecewise is not None else law.sigma_hat.tolist()
        eta, u_a, u_m, x_hat = law.eta.tolist(), self._u_a, self._u_m, law.predictor.state.tolist()
        out = {
            "l1_theta_hat_depth_n": th[0],
            "l1_theta_hat_pitch_nm": th[1],
            "l1_sigma_hat_depth_n": sg[0],
            "l1_sigma_hat_pitch_nm": sg[1],
            "l1_eta_hat_depth_n": eta[0],
            "l1_eta_hat_pitch_nm": eta[1],
            "l1_u_a_depth_n": u_a[0],
            "l1_u_a_pitch_nm": u_a[1],
            "l1_u_m_depth_n": u_m[0],
            "l1_u_m_pitch_nm": u_m[1],
            "l1_predicted_depth_m": x_hat[0],
            "l1_predicted_pitch_rad": x_hat[1],
        }
        out.update(self.augmentation_state())
        return out


class L1Controller(L1Family[L1Gains]):
    """The thesis' L1 adaptive depth-pitch controller (ch. 5.5), zero initial estimates (Table 8.2)."""

    name = "l1"
    Gains = L1Gains
    description = "L1 adaptive (eq. 5.20-5.31): predictor, projection, low-pass D(s) = 1/s"
    colour = "tab:blue"
