"""Where the driven axes' references come from: held setpoints reached at bounded rate, or a plan.

A plan flies in two phases: a bounded-rate ``transition`` from wherever the reference is to
the plan's first point, then ``running`` (the plan's own references) until its end, then
``finished`` (it holds its last point).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Literal

from acrov_core.signals import Reference
from acrov_core.trajectories import Envelope

from .modes import Mode
from .pilot_input import PilotCommand
from acrov_server.settings import Settings
from .shaping import Shaper
from .store import FlyingPlan

__all__ = ["ReferenceSource", "PlanRun", "PITCH_INPUT_RATE_RADPS"]

#: Full pitch input moves an auto-pitch setpoint this fast [rad/s].
PITCH_INPUT_RATE_RADPS = 0.1

Phase = Literal["transition", "running", "finished"]


@dataclass(slots=True)
class PlanRun:
    plan: FlyingPlan
    phase: Phase = "transition"
    started_t_s: float | None = None

    def progress(self, t_s: float) -> dict[str, Any]:
        elapsed = 0.0 if self.started_t_s is None else min(t_s - self.started_t_s, self.plan.duration_s)
        return {"id": self.plan.id, "name": self.plan.name, "phase": self.phase, "elapsed_s": elapsed,
                "duration_s": self.plan.duration_s, "started_t_s": self.started_t_s}


class ReferenceSource:
    """The depth and pitch shapers and the plan in flight; ``record(kind, **data)`` hears the phases."""

    def __init__(self, settings: Settings, envelope: Envelope, *, period_s: float,
                 record: Callable[..., None]) -> None:
        self.settings = settings
        self.envelope = envelope
        self.period_s = period_s
        self.record = record
        self.depth = Shaper(settings.depth_rate_limit_mps, settings.depth_acc_limit_mps2, snap=0.002)
        self.pitch = Shaper(settings.pitch_rate_limit_radps, settings.pitch_acc_limit_radps2, snap=0.002)
        self.run: PlanRun | None = None

    def hold(self, depth_m: float, pitch_rad: float) -> None:
        """Both shapers at rest at these values."""
        self.depth.reset(depth_m)
        self.pitch.reset(pitch_rad)

    def set_targets(self, depth_m: float | None, pitch_rad: float | None) -> None:
        if depth_m is not None:
            self.depth.target = depth_m
        if pitch_rad is not None:
            self.pitch.target = pitch_rad

    # --- plans ---------------------------------------------------------------------------
    def start(self, plan: FlyingPlan, *, at_t_s: float | None = None) -> PlanRun:
        """Fly ``plan``: from a transition, or (``at_t_s``) running from that vehicle time at once."""
        self.set_targets(plan.first_depth_m, plan.first_pitch_rad)
        self.run = PlanRun(plan) if at_t_s is None else PlanRun(plan, "running", at_t_s)
        return self.run

    def stop(self) -> None:
        self.run = None

    # --- one period ----------------------------------------------------------------------
    def shaped(self, *, vmax_depth: float | None = None) -> Reference:
        dt = self.period_s
        d, dv, da = self.depth.step(dt, vmax=vmax_depth)
        p, pv, pa = self.pitch.step(dt)
        return Reference(d, p, dv, pv, da, pa)

    def auto(self, mode: Mode, cmd: PilotCommand, measured: tuple[float, float]) -> Reference:
        """Auto axes hold their setpoint (the stick moves it at the slew rate); manual axes follow the measurement."""
        dt, env = self.period_s, self.envelope
        if mode.auto_depth:
            self.depth.target = min(env.depth_max_m, max(env.depth_min_m, self.depth.target
                                                         + cmd.heave * self.settings.depth_rate_limit_mps * dt))
            d, dv, da = self.depth.step(dt)
        else:
            d, dv, da = measured[0], 0.0, 0.0
        if mode.auto_pitch:
            self.pitch.target = min(env.max_pitch_rad, max(-env.max_pitch_rad, self.pitch.target
                                                           + cmd.pitch * PITCH_INPUT_RATE_RADPS * dt))
            p, pv, pa = self.pitch.step(dt)
        else:
            p, pv, pa = measured[1], 0.0, 0.0
        return Reference(d, p, dv, pv, da, pa)

    def from_plan(self, t_s: float) -> Reference:
        """The plan's reference at vehicle time ``t_s`` (the transition first)."""
        run = self.run
        assert run is not None
        if run.phase == "transition":
            ref = self.shaped()
            if not (self.depth.settled and self.pitch.settled):
                return ref
            run.phase, run.started_t_s = "running", t_s
            self.record("trajectory_running", id=run.plan.id)
        assert run.started_t_s is not None
        elapsed = t_s - run.started_t_s
        if run.phase == "running" and elapsed >= run.plan.duration_s:
            run.phase = "finished"
            self.record("trajectory_finished", id=run.plan.id)
        return run.plan.reference.reference(elapsed)

    def targets(self, reference: Reference, driven: tuple[bool, bool], *,
                surfaced: bool) -> tuple[float | None, float | None]:
        """Where each driven axis is heading (the plan's reference while it runs; None: the axis is not driven)."""
        run = self.run
        if run is not None and run.phase != "transition":
            return reference.depth_m, reference.pitch_rad
        return (self.depth.target if driven[0] and not surfaced else None,
                self.pitch.target if driven[1] and not surfaced else None)
