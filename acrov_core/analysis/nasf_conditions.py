"""Gain conditions of the NASF controller (App. B), recovered from Fossen's Lyapunov argument.

Derivation
----------
With the commanded acceleration ``a_n = eta_dd_des - K_p e - K_i int(e) - K_d e_dot``
(eq. 4.9/4.15, ``e = eta - eta_des``) and the certainty-equivalence law ``tau = Phi theta_hat``
(eq. 4.7), the error obeys, per axis (all gains diagonal, so each axis is scalar),

    e_dd + K_d e_d + K_p e + K_i int(e) = w,

``w`` the parameter error seen through the regressor (``M^-1 Phi theta_tilde`` mapped to the
earth frame), i.e. ``x' = A x + B w`` with ``x = [int(e), e, e_dot]``,

    A = [[0, 1, 0], [0, 0, 1], [-K_i, -K_p, -K_d]],   B = [0, 0, 1]^T,

and the adaptation uses the combined error ``y_A = c0 e + c1 e_dot = C x``,
``C = [0, c0, c1]`` (eq. 4.11). Fossen's Lyapunov function (Fossen 2002; 1994 for PD)

    V = x^T P x + theta_tilde^T Gamma^-1 theta_tilde,

has ``V' = -x^T Q x + 2 (x^T P B - y_A) w`` once the update law (eq. 4.10, gradient of
``y_A`` through the regressor) has cancelled the parameter terms. The cross term vanishes
for every regressor only if ``P B = C^T``, so the last column of ``P`` is ``[0, c0, c1]``.
Writing ``Q = -(A^T P + P A)``, ``Q_11 = 2 K_i P_13 = 0`` because ``P_13 = C_1 = 0``, so
``Q >= 0`` forces the rest of its first row to vanish (``P_11 = c0 K_i``, ``P_12 = c1 K_i``);
choosing ``P_22 = c0 K_d + c1 K_p`` makes ``Q`` diagonal. That fixes ``P``:

    P = [[c0 K_i, c1 K_i, 0], [c1 K_i, c0 K_d + c1 K_p, c0], [0, c0, c1]]
    Q = diag(0, 2 (c0 K_p - c1 K_i), 2 (c1 K_d - c0))

``V > 0`` needs ``P > 0`` and ``V' = -x^T Q x <= -beta (e^2 + e_dot^2)`` needs the last two
diagonal entries of ``Q`` above ``beta``; Barbalat's lemma then gives ``e, e_dot -> 0``
(ch. 4.3 / App. B). By Sylvester's criterion on the trailing principal minors of ``P``:

    (i)   c1 (c0 K_d + c1 K_p) > c0^2                       [P's lower 2 x 2 block]
    (i')  c0 [c1 (c0 K_d + c1 K_p) - c0^2] > c1^3 K_i        [det P > 0; needs K_i > 0]
    (ii)  2 (c0 K_p - c1 K_i) > beta
    (iii) 2 (c1 K_d - c0) > beta

(and ``c0, c1 > 0``, ``K_i >= 0``). With ``K_i = 0`` the integral state drops out and these
are exactly App. B's printed (i)-(iii) and Fossen's PD conditions: the text kept the PD case
although eq. 4.9 has an integral term, which adds ``- c1 K_i`` to (ii) and the determinant
condition (i'). (ii) and (iii) are the positive realness of ``C (sI - A)^-1 B``,
``Re = w^2 [(c0 K_p - c1 K_i) + (c1 K_d - c0) w^2] / |.|^2``. Together (i)-(iii) imply, by
LaSalle, that the error dynamics ``s^3 + K_d s^2 + K_p s + K_i`` is Hurwitz
(``K_d K_p > K_i``, Routh); conversely, by Lyapunov's theorem (``Q >= 0`` and ``e, e_dot``
observe the whole state when ``K_i > 0``), (ii), (iii) and a Hurwitz error dynamics give
``P > 0``. So the set is equivalent to {(ii), (iii), Hurwitz}: (i) and (i') are kept because
App. B states (i), and the Hurwitz line is reported because it names the usual culprit.

What this says about Table 8.1
------------------------------
With ``c0 = 0.3`` on ``e`` and ``c1 = 0.1`` on ``e_dot`` as eq. 4.11 and Table 8.1 read,
(iii) fails on both axes (``c1 K_d < c0``). Swapping the roles (0.1 on ``e``, 0.3 on
``e_dot``), the depth gains satisfy every condition. The pitch gains (K_p 0.4, K_i 2,
K_d 0.6) cannot satisfy any such condition: ``K_d K_p = 0.24 < K_i = 2``, their error
dynamics is unstable, so no Lyapunov function of this kind exists. See
``docs/stability-analysis.md``.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

__all__ = [
    "DEFAULT_BETA",
    "NasfInequality",
    "NasfAxisConditions",
    "NasfConditions",
    "lyapunov_matrices",
    "nasf_axis_conditions",
    "nasf_conditions",
]

DEFAULT_BETA = 1e-3
"""The "small positive constant" beta of App. B (the thesis gives no value)."""


class NasfInequality(BaseModel):
    """One inequality ``lhs > rhs`` with its values."""

    model_config = ConfigDict(frozen=True)

    name: str = Field(description="'i', 'i_det', 'ii', 'iii' (App. B numbering, i_det recovered) or 'hurwitz'")
    expression: str
    lhs: float
    rhs: float
    margin: float = Field(description="lhs - rhs; negative: fails by this much")
    satisfied: bool


class NasfAxisConditions(BaseModel):
    """The conditions for one axis (diagonal gains make the axes independent)."""

    model_config = ConfigDict(frozen=True)

    axis: str
    kp: float
    ki: float
    kd: float
    inequalities: list[NasfInequality]
    satisfied: bool
    failed: list[str] = Field(description="Names of the failing inequalities")


class NasfConditions(BaseModel):
    """The conditions for every axis."""

    model_config = ConfigDict(frozen=True)

    c0: float = Field(description="Weight of e in y_A = c0 e + c1 e_dot (eq. 4.11)")
    c1: float = Field(description="Weight of e_dot in y_A")
    beta: float
    axes: list[NasfAxisConditions]
    satisfied: bool


def lyapunov_matrices(c0: float, c1: float, kp: float, ki: float, kd: float
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Matrices of the derivation: ``A, B, C, P, Q`` with ``P B = C^T`` and ``A^T P + P A = -Q``.

    Parameters
    ----------
    c0, c1 : float
        Combined-error weights (eq. 4.11).
    kp, ki, kd : float
        PID gains of the commanded acceleration (eq. 4.9), one axis.

    Returns
    -------
    tuple of ndarray
        ``A`` (3 x 3), ``B`` (3 x 1), ``C`` (1 x 3), ``P`` (3 x 3), ``Q`` (3 x 3), states
        ``[int(e), e, e_dot]``.
    """
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-ki, -kp, -kd]])
    b = np.array([[0.0], [0.0], [1.0]])
    c = np.array([[0.0, c0, c1]])
    p = np.array([[c0 * ki, c1 * ki, 0.0], [c1 * ki, c0 * kd + c1 * kp, c0], [0.0, c0, c1]])
    q = np.diag([0.0, 2.0 * (c0 * kp - c1 * ki), 2.0 * (c1 * kd - c0)])
    return a, b, c, p, q


def _inequality(name: str, expression: str, lhs: float, rhs: float) -> NasfInequality:
    return NasfInequality(name=name, expression=expression, lhs=lhs, rhs=rhs, margin=lhs - rhs,
                          satisfied=bool(lhs > rhs))


def nasf_axis_conditions(c0: float, c1: float, kp: float, ki: float, kd: float, *,
                         beta: float = DEFAULT_BETA, axis: str = "axis") -> NasfAxisConditions:
    """Check the recovered App. B conditions for one axis.

    Parameters
    ----------
    c0, c1 : float
        Combined-error weights, ``y_A = c0 e + c1 e_dot`` (eq. 4.11), > 0.
    kp, ki, kd : float
        PID gains of eq. 4.9 for this axis, ``kp, kd > 0``, ``ki >= 0``.
    beta : float
        Small positive constant of App. B (ii)-(iii).
    axis : str
        Label.

    Returns
    -------
    NasfAxisConditions
    """
    if c0 <= 0 or c1 <= 0 or beta <= 0:
        raise ValueError("c0, c1 and beta must be positive")
    if kp < 0 or ki < 0 or kd < 0:
        raise ValueError("kp, ki and kd must be non-negative")
    block = c1 * (c0 * kd + c1 * kp)
    checks = [_inequality("i", "c1 (c0 Kd + c1 Kp) > c0^2", block, c0 * c0)]
    if ki > 0:
        checks.append(_inequality("i_det", "c0 [c1 (c0 Kd + c1 Kp) - c0^2] > c1^3 Ki",
                                  c0 * (block - c0 * c0), c1 ** 3 * ki))
    checks += [
        _inequality("ii", "2 (c0 Kp - c1 Ki) > beta", 2.0 * (c0 * kp - c1 * ki), beta),
        _inequality("iii", "2 (c1 Kd - c0) > beta", 2.0 * (c1 * kd - c0), beta),
        _inequality("hurwitz", "Kd Kp > Ki (error dynamics s^3 + Kd s^2 + Kp s + Ki Hurwitz)", kd * kp, ki),
    ]
    if ki == 0:  # PD: the error dynamics is s^2 + Kd s + Kp, Hurwitz iff Kp, Kd > 0
        checks[-1] = _inequality("hurwitz", "Kp Kd > 0 (error dynamics s^2 + Kd s + Kp Hurwitz)", kd * kp, 0.0)
    failed = [c.name for c in checks if not c.satisfied]
    return NasfAxisConditions(axis=axis, kp=kp, ki=ki, kd=kd, inequalities=checks, satisfied=not failed,
                              failed=failed)


def nasf_conditions(c0: float, c1: float, kp: float | Sequence[float], ki: float | Sequence[float],
                    kd: float | Sequence[float], *, beta: float = DEFAULT_BETA,
                    axis_names: Sequence[str] | None = None) -> NasfConditions:
    """Check the recovered App. B conditions for diagonal gain matrices (one entry per axis).

    Parameters
    ----------
    c0, c1 : float
        Combined-error weights (eq. 4.11).
    kp, ki, kd : float or sequence of float
        Diagonals of K_p, K_i, K_d (same length; a scalar is one axis).
    beta : float
        Small positive constant of App. B.
    axis_names : sequence of str, optional
        Labels; default ``["depth", "pitch"]`` for two axes, else ``axis0, axis1, ...``.

    Returns
    -------
    NasfConditions
    """
    kps, kis, kds = (np.atleast_1d(np.asarray(g, dtype=float)) for g in (kp, ki, kd))
    if not (kps.shape == kis.shape == kds.shape) or kps.ndim != 1:
        raise ValueError("kp, ki and kd must have the same number of entries (one per axis)")
    n = kps.size
    names = list(axis_names) if axis_names is not None else (
        ["depth", "pitch"] if n == 2 else [f"axis{i}" for i in range(n)])
    if len(names) != n:
        raise ValueError(f"{len(names)} axis names for {n} axes")
    axes = [nasf_axis_conditions(c0, c1, float(p), float(i), float(d), beta=beta, axis=name)
            for p, i, d, name in zip(kps, kis, kds, names)]
    return NasfConditions(c0=c0, c1=c1, beta=beta, axes=axes, satisfied=all(a.satisfied for a in axes))
