"""What the MAVLink side needs of the running server: a port, so that it imports nothing of the web side.

:class:`acrov_server.web.runtime.Runtime` has these members; the MAVLink service and its
commands are typed against this protocol, and the web side hands its runtime in.
"""

from __future__ import annotations

from typing import Any, Callable, Protocol, TypeVar

from acrov_core.closed_loop.simulation import SimConfig

from acrov_server.control.lease import LeaseManager
from acrov_server.control.store import SCENARIO_TRAJECTORY_ID, FlyingPlan
from acrov_server.control.supervisor import StateSnapshot, Supervisor
from acrov_server.control.telemetry_frame import ModeOut, TelemetryFrame
from acrov_server.jobs.offload import Offload
from acrov_server.settings import Settings

__all__ = ["VehicleRuntime", "MarkMaker", "SCENARIO_TRAJECTORY_ID"]

T = TypeVar("T")


class MarkMaker(Protocol):
    """Where a ground station's IMAGE_START_CAPTURE lands: a mark (:class:`acrov_server.media.marks.MarkBook`)."""

    async def create(self, *, note: str, severity: str, source: str) -> dict[str, Any]:
        """Mark now: the camera's frame and the telemetry of this period, with the note."""
        ...


class VehicleRuntime(Protocol):
    """The running server as the MAVLink side sees it: the latest frame, the state, and the command path."""

    settings: Settings
    config: SimConfig
    leases: LeaseManager
    offload: Offload
    latest: TelemetryFrame | None
    snapshot: StateSnapshot
    marks: MarkMaker

    async def command(self, apply: Callable[[Supervisor], T]) -> T:
        """Apply ``apply`` on the control loop's thread between two periods; its result or its refusal."""
        ...

    async def arm(self, *, force: bool = False) -> ModeOut:
        """Arm after the pre-dive checks (:class:`~acrov_server.control.refusals.PrearmRefused` names the failed)."""
        ...

    def estop(self, received_at: float) -> int:
        """Latch E-STOP (the short path: read by the loop every period); its ticket."""
        ...

    async def prepare(self, plan_id: str) -> FlyingPlan | None:
        """A stored plan ready to fly, or None if there is no such plan."""
        ...
