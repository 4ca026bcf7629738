"""Advice while flying: what the telemetry means and what to do, from the frames the web side receives.

The advisor runs on the web side, on the frames the loop publishes (never in a control period):
each :meth:`Advisor.observe` is a few appends and comparisons; a window's arithmetic runs once
every few seconds. It raises advice, not alarms, each with its evidence and one suggested action:

- ``payload``: the floatability W - B changed since the dive's start (the heave force balance of
  :mod:`acrov_core.analysis.heave_balance`, with the vehicle's mass and damping), in grams;
  the controller's own estimate of it (the PID's integral, the L1 and NASF estimates) is in the
  evidence;
- ``thrust_reserve``: a vertical thruster within a fraction of its limit for some seconds;
- ``oscillation``: the monitor's oscillation alert, its axis and frequency, and for a PID a
  gain change the validator accepts and predicts to damp it
  (:func:`acrov_core.analysis.damping_advice.damping_suggestion`; computed by the runtime in a
  worker process, then :meth:`Advisor.complete` fills it in);
- ``sensor_quality``: the depth's noise beyond the sensor's datasheet;
- ``depth_drift``: the depth reading drifting while the vehicle rests (disarmed: it floats at the
  surface or sits on the bottom, so a true depth cannot change), faster than the sensor's
  datasheet drift and beyond what its noise explains.

The runtime publishes each as an alert ``advice_<code>`` (severity info: the console's alerts
panel shows it as advice, events.jsonl and the MCAP record it, MAVLink sends a STATUSTEXT) and
as an ``advice`` event with the evidence. Thresholds are settings (``advice_*``).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from acrov_core.analysis.damping_advice import DampingSuggestion
from acrov_core.analysis.heave_balance import HeaveBalance, WindowEstimate
from acrov_core.closed_loop.simulation import SimConfig
from acrov_core.plant.thrusters import vertical_thrusters

from acrov_server.control.telemetry_frame import TelemetryFrame
from acrov_server.settings import Settings

__all__ = ["Advice", "Advisor", "ADVICE_CODES", "CONTROLLER_ESTIMATES"]

ADVICE_CODES = ("payload", "thrust_reserve", "oscillation", "sensor_quality", "depth_drift")
#: Each controller family's own estimate of the heave disturbance (internal state key), for the evidence.
CONTROLLER_ESTIMATES = ("pid_depth_integral_n", "l1_sigma_hat_depth_n", "nasf_wmb_n")
_AGREE = 0.2  # two consecutive windows agree within this fraction of their mean
_KEEP_WINDOWS = 20  # windows kept for the evidence's plot
_NOISE_WINDOW_S = 5.0
#: The drift's window, vehicle time [s]: long enough that the noise's share of a fitted slope is small
#: (2 mm of noise at 10 Hz: a standard error of 0.04 mm/s over 30 s, against a drift of 0.2 mm/s).
_DRIFT_WINDOW_S = 30.0
_DRIFT_SIGMAS = 4.0  # a slope this many standard errors from zero is no noise
#: The attitude's rates under which the resting vehicle counts as still [rad/s] (prearm_still_radps' default).
_STILL_RADPS = 0.2
#: A window's depth slope under which the disarmed vehicle counts as resting [m/s]: faster, it is still rising
#: to the surface or sinking to the bottom (slower, one depth sensor cannot tell such a motion from a drift).
_REST_MPS = 0.01


@dataclass(frozen=True)
class Advice:
    """One piece of advice: ``code`` (of :data:`ADVICE_CODES`), the sentence, the evidence, one action.

    ``action`` is None, or ``{"kind": "gains", "label": ..., "changes": {gain: value}}`` (applied by the
    ordinary gain edit, PATCH /api/controller/gains; reverted by its revert) or ``{"kind": "hint",
    "label": ...}``. ``pending_axis``: an oscillation whose gain change is still to be computed.
    """

    code: str
    message: str
    t_s: float
    evidence: dict[str, Any] = field(default_factory=dict)
    action: dict[str, Any] | None = None
    pending_axis: str | None = None

    @property
    def alert_code(self) -> str:
        return f"advice_{self.code}"

    def as_dict(self) -> dict[str, Any]:
        return {"code": self.code, "message": self.message, "t_s": self.t_s, "evidence": self.evidence,
                "action": self.action}

    @property
    def plot(self) -> list[list[float]]:
        """The evidence's series worth plotting, ``[t_s, value]`` pairs: the payload's windows (W - B [N]) or
        the oscillating axis' error (m or rad); empty for the others."""
        for key in ("windows", "error"):
            series = self.evidence.get(key)
            if isinstance(series, list) and len(series) >= 2:
                return [[float(t), float(v)] for t, v in series]
        return []


Change = tuple[str, Advice | None]  # (code, the advice now; None: it no longer holds)


class Advisor:
    """Watches the frames; :meth:`observe` returns the advice raised, changed or ended by this frame."""

    def __init__(self, settings: Settings, config: SimConfig) -> None:
        self.settings = settings
        self.vehicle = config.vehicle
        # The thrusters with a heave component, each with its (reverse, forward) limit [N]: 5 and 6 on the AC-ROV.
        self.vertical = vertical_thrusters(config.thrusters)
        self.limits_n = tuple((u.reverse_n, u.forward_n) for u in config.thrusters.geometry_units)
        self.noise_m = config.sensors.depth_noise_m
        self.balance = HeaveBalance(config.vehicle, window_s=settings.advice_window_s)
        self.current: dict[str, Advice] = {}
        self.dismissed: dict[str, float] = {}  # code -> the evidence's value when dismissed
        self._reset_state()

    def _reset_state(self) -> None:
        self._baseline: WindowEstimate | None = None
        self._baseline_estimates: dict[str, float] = {}
        self._windows: deque[WindowEstimate] = deque(maxlen=_KEEP_WINDOWS)
        self._last_t = -math.inf
        self._low_since: float | None = None
        self._ok_since: float | None = None
        self._oscillating = False
        self._errors: deque[tuple[float, float, float]] = deque()  # (t, depth error, pitch error)
        self._depths: list[tuple[float, float]] = []
        self._noisy = 0
        self._resting: list[tuple[float, float]] = []
        self._drifting: list[float] = []  # the slopes [m/s] of the last windows judged drifting

    # --- each frame ---------------------------------------------------------------------
    def observe(self, frame: TelemetryFrame) -> list[Change]:
        """This frame's changes of advice (usually none)."""
        out: list[Change] = []
        if frame.t < self._last_t:  # a reset: a new dive
            self._reset_state()
            out += [(code, None) for code in list(self.current)]
            self.current.clear()
            self.dismissed.clear()
        self._last_t = frame.t
        self._payload(frame, out)
        self._reserve(frame, out)
        self._oscillation(frame, out)
        self._noise(frame, out)
        self._drift(frame, out)
        return out

    def complete(self, advice: Advice, suggestion: DampingSuggestion | None) -> Advice:
        """An oscillation's advice with its gain change (None: no PID change passes; the advice is the switch)."""
        if suggestion is None:
            return replace(advice, pending_axis=None, action={
                "kind": "hint", "label": "switch to pid or l1_ext_sat, or lower the gains"})
        before, after = suggestion.margins_before, suggestion.margins_after
        changes = ", ".join(f"{k} {v:g}" for k, v in suggestion.changes.items())
        message = (f"{advice.message}: try {changes} (phase margin {_deg(before)} -> {_deg(after)}, gain margin "
                   f"{_db(before)} -> {_db(after)}; the validator accepts it)")
        evidence = {**advice.evidence, "margins_before": before, "margins_after": after}
        done = replace(advice, message=message, evidence=evidence, pending_axis=None,
                       action={"kind": "gains", "label": f"Apply {changes}", "changes": suggestion.changes})
        if advice.code in self.current:
            self.current[advice.code] = done
        return done

    def dismiss(self, code: str) -> bool:
        """The pilot dismissed ``code``: not shown again until its evidence changes materially."""
        advice = self.current.pop(code, None)
        if advice is None:
            return False
        self.dismissed[code] = float(advice.evidence.get("value", 0.0))
        return True

    def _set(self, out: list[Change], advice: Advice, value: float, *, tolerance: float) -> None:
        """Raise or update ``advice`` unless dismissed at about the same ``value`` (``tolerance``, same unit)."""
        code = advice.code
        muted = self.dismissed.get(code)
        if muted is not None and abs(value - muted) < tolerance:
            return
        self.dismissed.pop(code, None)
        shown = self.current.get(code)
        if shown is not None and abs(float(shown.evidence.get("value", 0.0)) - value) < tolerance:
            return
        advice = replace(advice, evidence={**advice.evidence, "value": value})
        self.current[code] = advice
        out.append((code, advice))

    def _end(self, out: list[Change], code: str) -> None:
        self.dismissed.pop(code, None)
        if self.current.pop(code, None) is not None:
            out.append((code, None))

    # --- payload ------------------------------------------------------------------------
    def _payload(self, f: TelemetryFrame, out: list[Change]) -> None:
        depth_valid = f.validity is None or f.validity.depth.valid
        holding = f.armed and f.mode.auto_depth and f.mode.active.value not in ("surface", "estop")
        if not (holding and depth_valid and f.state.depth_m > self.vehicle.hull_height_m):
            self.balance.reset()  # half out of the water, or not held: the balance does not apply
            return
        window = self.balance.add(f.t, f.state.depth_rate_mps, f.applied.tau_z_n)
        if window is None:
            return
        if self._baseline is None:
            self._baseline = window
            self._baseline_estimates = _estimates(f)
            return
        self._windows.append(window)
        self._judge_payload(f, out)

    def _judge_payload(self, f: TelemetryFrame, out: list[Change]) -> None:
        assert self._baseline is not None
        g = self.vehicle.gravity_mps2
        threshold_n = self.settings.advice_payload_g * 1e-3 * g
        last = [w.floatability_n - self._baseline.floatability_n for w in list(self._windows)[-2:]]
        if len(last) < 2:
            return
        mean = sum(last) / 2
        agree = abs(last[0] - last[1]) <= max(_AGREE * abs(mean), threshold_n / 2)
        if all(abs(d) < threshold_n for d in last):
            self._end(out, "payload")
            return
        if not (agree and abs(mean) >= threshold_n):
            return
        grams = mean / g * 1e3
        heavier = "heavier" if grams > 0 else "lighter"
        now = _estimates(f)
        own = {k: {"at_start": self._baseline_estimates.get(k), "now": v} for k, v in now.items()}
        advice = Advice("payload", f"the vehicle is {abs(grams):.0f} g {heavier} than at the dive's start (W - B "
                        f"{mean:+.2f} N from the heave balance): surface and trim it, or fly on knowing the "
                        f"thrusters carry it", f.t,
                        evidence={"estimate_g": grams, "floatability_change_n": mean,
                                  "baseline_floatability_n": self._baseline.floatability_n,
                                  "windows": [[w.t_end_s, w.floatability_n] for w in self._windows],
                                  "controller_estimates": own},
                        action={"kind": "hint", "label": "surface and trim"})
        self._set(out, advice, grams, tolerance=self.settings.advice_payload_g / 3)

    # --- thrust reserve -------------------------------------------------------------------
    def _reserve(self, f: TelemetryFrame, out: list[Change]) -> None:
        driven = f.armed and (f.mode.auto_depth or f.mode.auto_pitch)
        used = {i: _share(f.thrust_n[i], self.limits_n[i]) for i in self.vertical if i < len(f.thrust_n)}
        if not used:
            return
        worst = max(used, key=lambda i: used[i])
        reserve = 1.0 - used[worst]
        low = driven and reserve < self.settings.advice_reserve_fraction
        hold_s = self.settings.advice_reserve_s
        if low:
            self._ok_since = None
            self._low_since = f.t if self._low_since is None else self._low_since
            if f.t - self._low_since >= hold_s:
                which = worst + 1
                limit = self.limits_n[worst][1 if f.thrust_n[worst] >= 0 else 0]
                advice = Advice("thrust_reserve", f"thruster {which} has been within "
                                f"{self.settings.advice_reserve_fraction * 100:.0f} % of its {abs(limit):g} N limit "
                                f"for {hold_s:g} s at {f.state.depth_rate_mps * 100:+.1f} cm/s: slow the plan, or "
                                "switch to l1_ext_sat", f.t,
                                evidence={"thruster": which, "reserve_fraction": reserve,
                                          "thrust_n": [f.thrust_n[i] for i in self.vertical]},
                                action={"kind": "hint", "label": "slow the plan or switch to l1_ext_sat"})
                self._set(out, advice, float(which), tolerance=0.5)
            return
        self._low_since = None
        self._ok_since = f.t if self._ok_since is None else self._ok_since
        if f.t - self._ok_since >= hold_s:
            self._end(out, "thrust_reserve")

    # --- oscillation ----------------------------------------------------------------------
    def _oscillation(self, f: TelemetryFrame, out: list[Change]) -> None:
        errors = self._errors
        errors.append((f.t, f.state.depth_m - f.reference.depth_m, f.state.pitch_rad - f.reference.pitch_rad))
        while errors and f.t - errors[0][0] > 20.0:
            errors.popleft()
        alert = next((a for a in f.alerts if a.code == "oscillation"), None)
        if alert is None:
            if self._oscillating:
                self._oscillating = False
                self._end(out, "oscillation")
            return
        if self._oscillating:
            return
        self._oscillating = True
        axis = "pitch" if alert.message.startswith("pitch") else "depth"
        column = 1 if axis == "depth" else 2
        series = [(t, e[column - 1]) for t, *e in errors]
        hz = _frequency_hz(series)
        unit = f"{hz:.2f} Hz" if hz is not None else "an unknown frequency"
        advice = Advice("oscillation", f"{axis} oscillates at {unit} under {f.controller}", f.t,
                        evidence={"axis": axis, "frequency_hz": hz, "controller": f.controller,
                                  "error": [[t, e] for t, e in series[-200:]]},
                        pending_axis=axis)
        self._set(out, advice, 1.0, tolerance=0.5)

    # --- sensor quality -------------------------------------------------------------------
    def _noise(self, f: TelemetryFrame, out: list[Change]) -> None:
        if self.noise_m <= 0 or (f.validity is not None and not f.validity.depth.valid):
            self._depths.clear()
            return
        self._depths.append((f.t, f.state.depth_m))
        if f.t - self._depths[0][0] < _NOISE_WINDOW_S:
            return
        t = np.array([p[0] for p in self._depths])
        d = np.array([p[1] for p in self._depths])
        self._depths.clear()
        residual = d - np.polyval(np.polyfit(t - t[0], d, 2), t - t[0])  # the slow motion removed
        noise = float(np.std(residual))
        factor = self.settings.advice_noise_factor
        self._noisy = self._noisy + 1 if noise > factor * self.noise_m else 0
        if self._noisy >= 2:
            advice = Advice("sensor_quality", f"the depth is noisier than its sensor should be: {noise * 100:.2f} cm "
                            f"against {self.noise_m * 100:.2f} cm in its datasheet: check the pressure sensor and its "
                            "wiring", f.t, evidence={"noise_m": noise, "datasheet_noise_m": self.noise_m},
                            action={"kind": "hint", "label": "check the depth sensor"})
            self._set(out, advice, noise * 100, tolerance=noise * 100 * 0.5)
        elif self._noisy == 0:
            self._end(out, "sensor_quality")

    # --- depth drift ----------------------------------------------------------------------
    def _drift(self, f: TelemetryFrame, out: list[Change]) -> None:
        """The depth's slope over windows of rest (disarmed and still), against the datasheet's drift."""
        still = abs(f.state.pitch_rate_radps) < _STILL_RADPS and abs(f.state.roll_rate_radps) < _STILL_RADPS
        valid = f.state.valid and (f.validity is None or f.validity.depth.valid)
        if f.armed or not still or not valid:
            self._resting.clear()  # flown, or moving: the depth may truly change
            return
        self._resting.append((f.t, f.state.depth_m))
        if f.t - self._resting[0][0] < _DRIFT_WINDOW_S:
            return
        t = np.array([p[0] for p in self._resting])
        d = np.array([p[1] for p in self._resting])
        self._resting.clear()
        slope, stderr = _slope(t - t[0], d)
        allowed = self.settings.advice_depth_drift_mps
        # Faster than _REST_MPS is the vehicle moving (rising to the surface, sinking), not a sensor drifting.
        drifting = _REST_MPS > abs(slope) > allowed and abs(slope) > _DRIFT_SIGMAS * stderr
        if not drifting:
            self._drifting.clear()
            self._end(out, "depth_drift")
            return
        self._drifting = [*self._drifting[-1:], slope]
        if len(self._drifting) < 2 or self._drifting[0] * self._drifting[1] <= 0:
            return  # two windows running, the same way: a depth zero's step or a knock moves one only
        mean = float(np.mean(self._drifting))
        per_min = mean * 60 * 100
        advice = Advice("depth_drift", f"the depth reading drifts {per_min:+.1f} cm/min while the vehicle rests, "
                        f"against {allowed * 6000:.1f} cm/min in its datasheet: zero the depth at the surface "
                        "(POST /api/depth/zero) before the dive, and check the pressure sensor if it goes on", f.t,
                        evidence={"drift_mps": mean, "datasheet_drift_mps": allowed, "window_s": _DRIFT_WINDOW_S,
                                  "slope_stderr_mps": stderr},
                        action={"kind": "hint", "label": "zero the depth at the surface"})
        self._set(out, advice, per_min, tolerance=max(abs(per_min) * 0.5, allowed * 6000))


def _slope(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """The least-squares slope of ``y`` over ``t`` and its standard error (same units per second)."""
    fit, residuals, *_ = np.polyfit(t, y, 1, full=True)
    dof = max(len(t) - 2, 1)
    sigma2 = float(residuals[0]) / dof if len(residuals) else 0.0
    spread = float(np.sum((t - t.mean()) ** 2))
    return float(fit[0]), math.sqrt(sigma2 / spread) if spread > 0 else math.inf


def _share(thrust_n: float, limits_n: tuple[float, float]) -> float:
    """How much of its limit in that direction a thruster uses (0 to 1)."""
    reverse, forward = limits_n
    return thrust_n / forward if thrust_n >= 0 else thrust_n / reverse


def _estimates(f: TelemetryFrame) -> dict[str, float]:
    return {k: float(v) for k, v in f.estimates.items() if k in CONTROLLER_ESTIMATES and v is not None}


def _frequency_hz(series: list[tuple[float, float]]) -> float | None:
    """From the sign changes of the error about its mean (two per cycle)."""
    if len(series) < 4:
        return None
    mean = sum(e for _, e in series) / len(series)
    crossings = [t for (t, a), (_, b) in zip(series, series[1:]) if (a - mean) * (b - mean) < 0]
    if len(crossings) < 3:
        return None
    return (len(crossings) - 1) / 2 / (crossings[-1] - crossings[0])


def _deg(m: dict[str, Any]) -> str:
    if not m.get("closed_loop_stable", True):
        return "unstable"
    v = m.get("phase_margin_deg")
    return "inf" if v is None else f"{v:.0f} deg"


def _db(m: dict[str, Any]) -> str:
    if not m.get("closed_loop_stable", True):
        return "unstable"
    v = m.get("gain_margin_db")
    return "inf" if v is None else f"{v:.1f} dB"
