"""L1 sufficient stability condition of an L1 adaptive design (thesis eq. 5.27 = C.4, App. C).

For the state-feedback L1 controller of ch. 5.4 (plant eq. 5.22, predictor 5.23, adaptation
5.24, control law 5.25) with ``H(s) = (sI - A_m)^-1 B_m`` and the filter
``C(s) = omega k D(s) (I + omega k D(s))^-1`` (eq. C.3 for ``D(s) = I/s``), the closed loop
is stable (Hovakimyan & Cao 2010, Th. 2.2.x as quoted in eq. 5.27) if

    ||G(s)||_L1 < (rho_r - ||k_g C(s) H(s)||_L1 ||r||_Linf - rho_in) / (L_rho_r rho_r + B)

with

- ``G(s) = H(s) (I - C(s))`` (eq. C.2),
- ``k_g = -(C A_m^-1 B_m)^-1`` (feed-forward prefilter, eq. 5.25),
- ``rho_in = ||s (sI - A_m)^-1||_L1 rho_0`` with ``||x_0||_inf <= rho_0``,
- ``rho_r > rho_in`` (App. C takes ``rho_r = rho_in + 3``),
- ``L_rho_r = (rho_bar_r / rho_r) d_gx(rho_bar_r)``, ``rho_bar_r = rho_r + gamma_1``,
- ``B >= ||g(t, 0)||_inf`` (Assumption 1), ``d_gx`` the bound on ``dg/dx`` (Assumption 2).

App. C's MATLAB listing evaluates every norm in the order of the product ``H C k_g``
(``HxCsKg = Hxm*Cs*kg``) and takes ``d_gx`` constant (25).

L1 norms (App. D.2, eq. D.3-D.4) are computed by impulse-response integration: python-control
has no L1 norm. The impulse response ``h(t) = C exp(A t) B`` is sampled exactly
(matrix-exponential stepping, vectorised in chunks), with two quadratures:

``"thesis"``
    App. C's own: ``impulse(G, 0:0.01:15)`` and ``sum(abs(h)) * dt`` (rectangle rule over
    every sample, t = 0 included, horizon 15 s). MATLAB's ``impulse`` leaves out the Dirac
    of a direct feedthrough, which matters for ``s (sI - A_m)^-1 = I + A_m (sI - A_m)^-1``.
``"converged"`` (default)
    Trapezoidal rule, exact across sign changes of the linearly interpolated ``h``;
    the horizon is doubled and then the step halved until the norm changes by less than
    ``rtol``. The grid and the last relative change are reported.

``include_feedthrough`` adds ``|D_ij|`` (the L1 norm of the Dirac ``D delta(t)``) to each
entry. Off by default, as the thesis computed it; on, ``rho_in`` is the bound that Hovakimyan
& Cao's definition actually gives (``||x_in||_Linf <= rho_in`` needs ``rho_in >= rho_0``).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, field_validator, model_validator

__all__ = [
    "Quadrature",
    "L1Norm",
    "L1Design",
    "L1ConditionResult",
    "impulse_samples",
    "l1_norm",
    "series",
    "filter_realisation",
    "appendix_c_design",
    "l1_condition",
]

Quadrature = Literal["thesis", "converged"]

THESIS_HORIZON_S = 15.0
"""Horizon of App. C's ``impulse(., 0:0.01:15)`` [s]."""
THESIS_STEP_S = 0.01
"""Step of App. C's ``impulse(., 0:0.01:15)`` [s]."""

_CHUNK = 16384  # samples integrated per batched product: bounded memory, few Python iterations
_MAX_SAMPLES = 4_000_000  # refinement budget per evaluation (keeps a CLI call well under 10 s)

Matrix = list[list[float]]
#: A state-space realisation (A, B, C, D).
StateSpace = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]


# --------------------------------------------------------------------------------------
# L1 norm by impulse-response integration
# --------------------------------------------------------------------------------------
class L1Norm(BaseModel):
    """An L1 norm (eq. D.3) and the grid it was computed on."""

    model_config = ConfigDict(frozen=True)

    value: float = Field(description="||G||_L1: max over outputs of the row sum of entry norms (eq. D.3)")
    entries: Matrix = Field(description="||g_ij||_L1 of every entry (i output, j input)")
    quadrature: Quadrature
    horizon_s: float = Field(description="Integration horizon [s]")
    step_s: float = Field(description="Sampling step of the impulse response [s]")
    rel_change: float | None = Field(
        None, description="Relative change of `value` at the last refinement (converged quadrature only)")
    converged: bool = Field(True, description="False if refinement hit its sample budget before rtol")
    include_feedthrough: bool = Field(False, description="Whether |D| (the Dirac at t = 0) is counted")


def _as2d(x: ArrayLike) -> NDArray[np.float64]:
    return np.atleast_2d(np.asarray(x, dtype=float))


def series(first: StateSpace, second: StateSpace) -> StateSpace:
    """Realisation of ``G2(s) G1(s)``: ``u -> first -> second -> y``.

    Parameters
    ----------
    first, second : tuple (A, B, C, D) of array_like
        Realisations; a static gain is ``(zeros((0, 0)), zeros((0, m)), zeros((p, 0)), D)``.

    Returns
    -------
    tuple (A, B, C, D) of ndarray
    """
    a1, b1, c1, d1 = (np.asarray(x, dtype=float) for x in first)
    a2, b2, c2, d2 = (np.asarray(x, dtype=float) for x in second)
    d1, d2 = np.atleast_2d(d1), np.atleast_2d(d2)
    n1, n2 = (0 if a.size == 0 else a.shape[0] for a in (a1, a2))
    a1, b1, c1 = a1.reshape(n1, n1), b1.reshape(n1, d1.shape[1]), c1.reshape(d1.shape[0], n1)
    a2, b2, c2 = a2.reshape(n2, n2), b2.reshape(n2, d2.shape[1]), c2.reshape(d2.shape[0], n2)
    a = np.block([[a1, np.zeros((n1, n2))], [b2 @ c1, a2]])
    return a, np.vstack([b1, b2 @ d1]), np.hstack([d2 @ c1, c2]), d2 @ d1


def impulse_samples(a: ArrayLike, b: ArrayLike, c: ArrayLike, horizon_s: float, step_s: float) -> NDArray[np.float64]:
    """Exact samples ``h(k dt) = C exp(A k dt) B``, ``k = 0 .. round(horizon / dt)``.

    Repeated doubling (``X[k + j] = Phi^j X[k]``, ``Phi = expm(A dt)``): a few batched
    matrix products instead of a Python loop over the samples.

    Parameters
    ----------
    a, b, c : array_like
        Realisation (n x n, n x m, p x n) of the strictly proper part.
    horizon_s, step_s : float
        Last sample time and sampling step [s].

    Returns
    -------
    ndarray, shape (N, p, m)
    """
    a, b, c = _as2d(a), _as2d(b), _as2d(c)
    result: np.ndarray = np.matmul(c, _state_samples(a, b, int(round(horizon_s / step_s)) + 1, scipy.linalg.expm(a * step_s)))
    return result


def _state_samples(a: NDArray[np.float64], b: NDArray[np.float64], count: int, phi: NDArray[np.float64]) -> NDArray[np.float64]:
    x = np.empty((count, a.shape[0], b.shape[1]))
    x[0] = b
    power, filled = phi, 1  # power == phi ** filled
    while filled < count:
        n = min(filled, count - filled)
        np.matmul(power, x[:n], out=x[filled:filled + n])
        filled += n
        if filled < count:
            power = power @ power
    return x


def _trapezoid_abs(h: NDArray[np.float64]) -> NDArray[np.float64]:
    """Sum over intervals of int |h| / dt for the linear interpolant of the samples ``h``."""
    h0, h1 = h[:-1], h[1:]
    abs_sum = np.abs(h0) + np.abs(h1)
    # Across a sign change the interpolant's |.| integrates to dt (h0^2 + h1^2) / (2 (|h0| + |h1|)).
    with np.errstate(invalid="ignore", divide="ignore"):
        crossing = np.where(abs_sum > 0.0, (h0 * h0 + h1 * h1) / abs_sum, 0.0)
    result: np.ndarray = 0.5 * np.where(h0 * h1 >= 0.0, abs_sum, crossing).sum(axis=0)
    return result


def _entry_integrals(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64], horizon_s: float, step_s: float,
                     quadrature: Quadrature) -> NDArray[np.float64]:
    """int_0^T |h_ij| dt for every entry, streamed in chunks of samples."""
    n_samples = int(round(horizon_s / step_s)) + 1
    if a.size == 0:
        return np.zeros((c.shape[0], b.shape[1]))
    chunk = min(n_samples, _CHUNK)
    x = _state_samples(a, b, chunk, scipy.linalg.expm(a * step_s))
    jump = scipy.linalg.expm(a * (step_s * chunk))  # advances a whole chunk exactly
    total = np.zeros((c.shape[0], b.shape[1]))
    previous = None
    start = 0
    while start < n_samples:
        count = min(chunk, n_samples - start)
        h = np.matmul(c, x[:count])
        if quadrature == "thesis":
            total += np.abs(h).sum(axis=0)
        else:
            if previous is not None:
                h = np.concatenate([previous[None], h])
            total += _trapezoid_abs(h)
            previous = h[-1]
        start += count
        if start < n_samples:
            x = np.matmul(jump, x)
    return total * step_s


def _pole_rates(a: NDArray[np.float64]) -> tuple[float, float]:
    """(slowest decay rate, largest pole modulus) [1/s]; raises if unstable."""
    if a.size == 0:
        return 1.0, 1.0
    eig = np.linalg.eigvals(a)
    if np.any(eig.real >= 0.0):
        raise ValueError(f"the L1 norm needs a stable system; eigenvalues {np.round(eig, 6).tolist()}")
    return float(np.min(-eig.real)), float(np.max(np.abs(eig)))


def l1_norm(
    a: ArrayLike,
    b: ArrayLike,
    c: ArrayLike,
    d: ArrayLike | None = None,
    *,
    quadrature: Quadrature = "converged",
    horizon_s: float | None = None,
    step_s: float | None = None,
    rtol: float = 1e-4,
    include_feedthrough: bool = False,
    refine: bool = True,
) -> L1Norm:
    """L1 norm of the stable system ``(A, B, C, D)`` (App. D.2, eq. D.3).

    Parameters
    ----------
    a, b, c, d : array_like
        State-space realisation; ``d`` defaults to zero.
    quadrature : {"converged", "thesis"}
        See the module docstring.
    horizon_s, step_s : float, optional
        ``"thesis"``: the grid (default 15 s and 0.01 s, App. C). ``"converged"``: the
        starting grid (default 12 time constants of the slowest pole but at least 15 s, and
        ``min(0.01 s, 0.2 / |fastest pole|)``), refined from there.
    rtol : float
        Relative change of the norm below which the converged quadrature stops refining.
    include_feedthrough : bool
        Count ``|D|`` (the Dirac at t = 0). MATLAB's ``impulse`` does not.
    refine : bool
        ``False``: evaluate the converged quadrature's rule once on the starting grid (for
        convergence studies); ``rel_change`` is then None.

    Returns
    -------
    L1Norm
    """
    a, b, c = _as2d(a), _as2d(b), _as2d(c)
    if a.size == 0:
        a = np.zeros((0, 0))
    d = np.zeros((c.shape[0], b.shape[1])) if d is None else _as2d(d)
    if quadrature not in ("thesis", "converged"):
        raise ValueError(f"quadrature must be 'thesis' or 'converged', not {quadrature!r}")
    slow, fast = _pole_rates(a)
    extra = np.abs(d) if include_feedthrough else 0.0

    def evaluate(h_s: float, dt: float) -> tuple[float, NDArray[np.float64]]:
        entries = _entry_integrals(a, b, c, h_s, dt, quadrature) + extra
        return float(entries.sum(axis=1).max()), entries

    if quadrature == "thesis":
        horizon = THESIS_HORIZON_S if horizon_s is None else horizon_s
        step = THESIS_STEP_S if step_s is None else step_s
        value, entries = evaluate(horizon, step)
        return L1Norm(value=value, entries=entries.tolist(), quadrature=quadrature, horizon_s=horizon,
                      step_s=step, include_feedthrough=include_feedthrough)

    horizon = max(THESIS_HORIZON_S, 12.0 / slow) if horizon_s is None else horizon_s
    step = min(THESIS_STEP_S, 0.2 / fast) if step_s is None else step_s
    value, entries = evaluate(horizon, step)
    if not refine:
        return L1Norm(value=value, entries=entries.tolist(), quadrature=quadrature, horizon_s=horizon,
                      step_s=step, include_feedthrough=include_feedthrough)
    change, converged = math.inf, True
    # Tail first (double the horizon), then quadrature (halve the step): the tail error does
    # not depend on the step and the quadrature error hardly on the horizon.
    for axis in ("horizon", "step"):
        change = math.inf
        while change > rtol:
            new_h, new_dt = (2.0 * horizon, step) if axis == "horizon" else (horizon, 0.5 * step)
            if new_h / new_dt > _MAX_SAMPLES:
                converged = False
                break
            new_value, new_entries = evaluate(new_h, new_dt)
            change = abs(new_value - value) / max(abs(new_value), 1e-300)
            value, entries, horizon, step = new_value, new_entries, new_h, new_dt
    return L1Norm(value=value, entries=entries.tolist(), quadrature=quadrature, horizon_s=horizon, step_s=step,
                  rel_change=change if math.isfinite(change) else None, converged=converged,
                  include_feedthrough=include_feedthrough)


# --------------------------------------------------------------------------------------
# Design and condition
# --------------------------------------------------------------------------------------
class L1Design(BaseModel):
    """An L1 design as eq. 5.22-5.27 need it: reference model, filter, and the bounds.

    Matrices are row lists (numpy arrays are accepted and converted). ``omega`` and ``k`` may
    be scalars (times the identity) or m x m matrices. ``D(s)`` is given by a strictly proper
    realisation ``(d_a, d_b, d_c)``; leave it out for App. C's ``D(s) = I/s``.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field("custom", description="Label shown in reports")
    a_m: Matrix = Field(description="Hurwitz reference-model matrix A_m = A - B_m k_m (n x n)")
    b_m: Matrix = Field(description="Input matrix B_m (n x m)")
    c_out: Matrix = Field(description="Output matrix C (m x n) used in k_g = -(C A_m^-1 B_m)^-1")
    omega: float | Matrix = Field(1.0, description="Input gain omega (known, eq. 5.22), scalar or m x m")
    k: float | Matrix = Field(description="Filter feedback gain k (eq. 5.25), scalar or m x m")
    d_a: Matrix | None = Field(None, description="D(s) realisation A (q x q); None: D(s) = I/s")
    d_b: Matrix | None = Field(None, description="D(s) realisation B (q x m)")
    d_c: Matrix | None = Field(None, description="D(s) realisation C (m x q)")
    rho_0: PositiveFloat = Field(description="Bound on ||x_0||_inf (rho_0, eq. 5.27)")
    g_bound: PositiveFloat = Field(description="B >= ||g(t, 0)||_inf (Assumption 1)")
    d_gx: PositiveFloat = Field(description="Bound on ||dg/dx||_inf (Assumption 2), taken constant")
    gamma_1: PositiveFloat = Field(description="gamma_1 > 0 in rho_bar_r = rho_r + gamma_1")
    r_linf: float = Field(ge=0.0, description="||r||_Linf, bound on the reference")
    rho_r_margin: PositiveFloat = Field(3.0, description="rho_r - rho_in (App. C: 3)")

    @field_validator("a_m", "b_m", "c_out", "omega", "k", "d_a", "d_b", "d_c", mode="before")
    @classmethod
    def _arrays_to_lists(cls, value: Any) -> Any:
        return value.tolist() if isinstance(value, np.ndarray) else value

    @model_validator(mode="after")
    def _check(self) -> "L1Design":
        a, b, c = self.am, self.bm, self.cm
        n, m = b.shape
        if a.shape != (n, n) or c.shape != (m, n):
            raise ValueError(f"shapes: a_m {a.shape}, b_m {b.shape}, c_out {c.shape}; need n x n, n x m, m x n")
        for label, mat in (("omega", self.omega_matrix), ("k", self.k_matrix)):
            if mat.shape != (m, m):
                raise ValueError(f"{label} must be a scalar or {m} x {m}")
        if (self.d_a is None) != (self.d_b is None) or (self.d_a is None) != (self.d_c is None):
            raise ValueError("give all of d_a, d_b, d_c or none (D(s) = I/s)")
        eig = np.linalg.eigvals(a)
        if np.any(eig.real >= 0.0):
            raise ValueError(f"a_m is not Hurwitz: eigenvalues {np.round(eig, 6).tolist()}")
        af = filter_realisation(self)[0]
        if af.size and np.any(np.linalg.eigvals(af).real >= 0.0):
            raise ValueError("the filter C(s) = omega k D (I + omega k D)^-1 is not stable")
        if abs(np.linalg.det(c @ np.linalg.solve(a, b))) < 1e-12:
            raise ValueError("C A_m^-1 B_m is singular: k_g does not exist")
        return self

    @property
    def am(self) -> NDArray[np.float64]:
        """A_m as an array."""
        return _as2d(self.a_m)

    @property
    def bm(self) -> NDArray[np.float64]:
        """B_m as an array."""
        return _as2d(self.b_m)

    @property
    def cm(self) -> NDArray[np.float64]:
        """C as an array."""
        return _as2d(self.c_out)

    def _square(self, value: float | Matrix) -> NDArray[np.float64]:
        m = len(self.b_m[0])
        return float(value) * np.eye(m) if isinstance(value, (int, float)) else _as2d(value)

    @property
    def omega_matrix(self) -> NDArray[np.float64]:
        """omega as an m x m array."""
        return self._square(self.omega)

    @property
    def k_matrix(self) -> NDArray[np.float64]:
        """k as an m x m array."""
        return self._square(self.k)

    @property
    def k_g(self) -> NDArray[np.float64]:
        """Feed-forward prefilter ``k_g = -(C A_m^-1 B_m)^-1`` (eq. 5.25)."""
        return -np.linalg.inv(self.cm @ np.linalg.solve(self.am, self.bm))


def filter_realisation(design: L1Design) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Realisation of ``C(s) = omega k D(s) (I + omega k D(s))^-1`` (eq. 5.25, C.3).

    With ``D = C_D (sI - A_D)^-1 B_D`` strictly proper: ``x_D' = A_D x_D + B_D (u - y)``,
    ``y = omega k C_D x_D``, i.e. unity feedback around ``omega k D(s)``.

    Returns
    -------
    tuple (A, B, C, D) of ndarray
    """
    m = design.bm.shape[1]
    if design.d_a is None:
        ad, bd, cd = np.zeros((m, m)), np.eye(m), np.eye(m)
    elif design.d_b is None or design.d_c is None:
        raise ValueError("a D(s) realisation needs all of d_a, d_b and d_c")
    else:
        ad, bd, cd = _as2d(design.d_a), _as2d(design.d_b), _as2d(design.d_c)
        if bd.shape != (ad.shape[0], m) or cd.shape != (m, ad.shape[0]):
            raise ValueError(f"D(s) realisation shapes {ad.shape}, {bd.shape}, {cd.shape} do not fit m = {m}")
    wk = design.omega_matrix @ design.k_matrix
    return ad - bd @ wk @ cd, bd, wk @ cd, np.zeros((m, m))


def _systems(design: L1Design) -> dict[str, StateSpace]:
    """Realisations of G = H (I - C), H C k_g and s (sI - A_m)^-1 (eq. C.2, App. C)."""
    a, b = design.am, design.bm
    n, m = b.shape
    h = (a, b, np.eye(n), np.zeros((n, m)))
    af, bf, cf, df = filter_realisation(design)
    one_minus_c = (af, bf, -cf, np.eye(m) - df)
    kg = (np.zeros((0, 0)), np.zeros((0, m)), np.zeros((m, 0)), design.k_g)
    return {
        "g": series(one_minus_c, h),
        "kg_c_h": series(series(kg, (af, bf, cf, df)), h),  # HxCsKg = Hxm*Cs*kg
        "s_resolvent": (a, np.eye(n), a, np.eye(n)),  # s (sI - A)^-1 = I + A (sI - A)^-1
    }


class L1ConditionResult(BaseModel):
    """Outcome of the sufficient condition eq. 5.27 (C.4) and the numbers that make it."""

    model_config = ConfigDict(frozen=True)

    design: str
    quadrature: Quadrature
    include_feedthrough: bool
    g_l1_norm: float = Field(description="||G(s)||_L1, G = H (I - C)")
    bound: float = Field(description="(rho_r - ||k_g C H||_L1 ||r||_inf - rho_in) / (L_rho_r rho_r + B)")
    satisfied: bool = Field(description="g_l1_norm < bound")
    margin: float = Field(description="bound - g_l1_norm (positive: satisfied)")
    rho_in: float = Field(description="||s (sI - A_m)^-1||_L1 rho_0")
    rho_r: float = Field(description="rho_in + rho_r_margin")
    L_rho_r: float = Field(description="(rho_r + gamma_1) d_gx / rho_r")
    kg_c_h_l1_norm: float = Field(description="||H C k_g||_L1")
    s_resolvent_l1_norm: float = Field(description="||s (sI - A_m)^-1||_L1")
    horizon_s: float = Field(description="Longest integration horizon used [s]")
    step_s: float = Field(description="Finest sampling step used [s]")
    rel_change: float | None = Field(None, description="Largest relative change at the last refinement")
    converged: bool = Field(description="Every norm reached rtol within the sample budget")


def l1_condition(
    design: L1Design,
    *,
    quadrature: Quadrature = "converged",
    rtol: float = 1e-4,
    include_feedthrough: bool = False,
) -> L1ConditionResult:
    """Evaluate the L1 sufficient condition (eq. 5.27 / C.4) for ``design``.

    Parameters
    ----------
    design : L1Design
    quadrature : {"converged", "thesis"}
        ``"thesis"`` reproduces App. C's listing (15 s, 0.01 s, rectangle rule).
    rtol : float
        Relative convergence tolerance of each norm (converged quadrature).
    include_feedthrough : bool
        Count the Dirac part of ``s (sI - A_m)^-1`` in ``rho_in`` (see the module docstring).

    Returns
    -------
    L1ConditionResult
    """
    norms = {key: l1_norm(*sys, quadrature=quadrature, rtol=rtol, include_feedthrough=include_feedthrough)
             for key, sys in _systems(design).items()}
    rho_in = norms["s_resolvent"].value * design.rho_0
    rho_r = rho_in + design.rho_r_margin
    l_rho_r = (rho_r + design.gamma_1) * design.d_gx / rho_r
    bound = (rho_r - norms["kg_c_h"].value * design.r_linf - rho_in) / (l_rho_r * rho_r + design.g_bound)
    g = norms["g"].value
    changes = [n.rel_change for n in norms.values() if n.rel_change is not None]
    return L1ConditionResult(
        design=design.name, quadrature=quadrature, include_feedthrough=include_feedthrough,
        g_l1_norm=g, bound=bound, satisfied=bool(g < bound), margin=bound - g,
        rho_in=rho_in, rho_r=rho_r, L_rho_r=l_rho_r,
        kg_c_h_l1_norm=norms["kg_c_h"].value, s_resolvent_l1_norm=norms["s_resolvent"].value,
        horizon_s=max(n.horizon_s for n in norms.values()), step_s=min(n.step_s for n in norms.values()),
        rel_change=max(changes) if changes else None, converged=all(n.converged for n in norms.values()),
    )


def appendix_c_design() -> L1Design:
    """The thesis' own depth-pitch design, exactly as App. C's MATLAB listing builds it.

    State ``X = [z, theta, z_dot, theta_dot]``. The listing's scaling (its comments say why):
    ``D55 = 0.17 / 4`` and ``M55 = 4 Iy`` (damping error left to the adaptation), ``B_m``
    times 0.01 with ``omega = 100 / 156.6`` (keeps omega in (0, 1]),
    ``k_m = [[150, 0, 20, 0], [0, 10, 0, 15]]``, ``k = 30 I``, ``D(s) = I/s``,
    ``rho_0 = 0.1``, ``B = 25``, ``d_gx = 25``, ``gamma_1 = 0.1``, ``||r||_inf = 1``,
    ``rho_r = rho_in + 3``. AC-ROV: m = 3 kg, D33 = 12 N s/m, Iy = m (l^2 + h^2) / 12 with
    l = 0.154 m and h = 0.152 m.

    Returns
    -------
    L1Design
    """
    mass_kg, d33 = 3.0, 12.0
    iy = mass_kg * (0.154 ** 2 + 0.152 ** 2) / 12.0
    m55, d55 = 4.0 * iy, 0.17 / 4.0
    a = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, -d33 / mass_kg, 0], [0, 0, 0, -d55 / m55]])
    b_m = np.array([[0, 0], [0, 0], [1 / mass_kg, 0], [0, 1 / m55]]) * 0.01
    k_m = np.array([[150, 0, 20, 0], [0, 10, 0, 15]], dtype=float)
    return L1Design(
        name="appendix-c",
        a_m=(a - b_m @ k_m).tolist(), b_m=b_m.tolist(), c_out=[[1, 0, 0, 0], [0, 1, 0, 0]],
        omega=100 / 156.6, k=30.0,
        rho_0=0.1, g_bound=25.0, d_gx=25.0, gamma_1=0.1, r_linf=1.0, rho_r_margin=3.0,
    )
