"""The per-axis mixer: one axis may stay manual while the controller drives the other.

The server flies every controller through it, and ``acrov recording rerun`` replays a
recording through it (:mod:`acrov_core.identification.rerun`), so that both see the same arithmetic.
"""

from __future__ import annotations

from typing import Any

from acrov_core.controllers.base import Controller
from acrov_core.signals import Reference, SensorSample, Wrench

__all__ = ["AxisMixer"]


class AxisMixer:
    """Wraps the active controller so one axis can stay manual while the other is auto.

    ``override`` is (heave force [N], pitch moment [N m]); None keeps the controller's output on
    that axis. An overridden axis is reported saturated to ``feedback`` (its output was not
    applied), so anti-windup freezes its integrator. With no override it is transparent: the
    seeded run through the server matches ``acrov run``.
    """

    def __init__(self, inner: Controller[Any]) -> None:
        self.inner = inner
        self.override: tuple[float | None, float | None] = (None, None)

    @property
    def name(self) -> str:
        return self.inner.name

    def reset(self) -> None:
        self.inner.reset()

    def use_compiled_kernels(self, on: bool = True) -> None:
        """The inner controller's kernels compiled or interpreted (:meth:`Controller.use_compiled_kernels`)."""
        self.inner.use_compiled_kernels(on)

    def engage(self, sample: SensorSample, current_output: Wrench, reference: Reference | None = None) -> None:
        self.inner.engage(sample, current_output, reference)

    def step(self, sample: SensorSample, reference: Reference) -> Wrench:
        out = self.inner.step(sample, reference)
        oz, ot = self.override
        if oz is None and ot is None:
            return out
        return Wrench(out.tau_z_n if oz is None else oz, out.tau_theta_nm if ot is None else ot)

    def feedback(self, applied: Wrench, saturated: tuple[bool, bool]) -> None:
        oz, ot = self.override
        self.inner.feedback(applied, (saturated[0] or oz is not None, saturated[1] or ot is not None))

    def internal_state(self) -> dict[str, float]:
        return self.inner.internal_state()
