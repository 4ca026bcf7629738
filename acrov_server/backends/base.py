"""What the control loop needs of a vehicle, simulated or real.

One :meth:`Backend.step` is one control period: sensor packet -> controller (or a manual
wrench) -> allocation and saturation -> thrusters. The hardware backend does the same with
the serial link in place of the plant (:mod:`.hardware`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

from acrov_core.controllers.base import ControlLaw
from acrov_core.plant.environment import BuoyancyChange, Impact
from acrov_core.sensing.sample_check import SensorStatus
from acrov_core.sensing.sensor_faults import SensorFault
from acrov_core.signals import Reference, Wrench
from acrov_core.closed_loop.simulation import Frame, SimConfig

from .link import LinkStats

__all__ = ["Backend", "NotSupported"]


class NotSupported(Exception):
    """The backend cannot do this (e.g. inject an impact on the real vehicle): HTTP 409."""

    code = "not_supported"


class Backend(ABC):
    name: str
    simulated: bool = False
    #: The vehicle's sensor packets set the pace: the loop ticks when one arrives (within its
    #: period's window, :meth:`wait_for_sample`) rather than on its own clock alone.
    paced: bool = False
    #: What the depth zero subtracts from the pressure sensor's depth before anything reads it [m]
    #: (POST /api/depth/zero at the surface: the sensor's offset there, e.g. the air pressure of the day).
    depth_offset_m: float = 0.0

    @property
    @abstractmethod
    def config(self) -> SimConfig:
        """Vehicle, thruster and sensor parameters (limits, geometry, period)."""

    @property
    def period_s(self) -> float:
        return self.config.control_period_s

    @property
    @abstractmethod
    def t_s(self) -> float:
        """Vehicle time [s]."""

    @property
    @abstractmethod
    def applied(self) -> Wrench:
        """The wrench last commanded after saturation."""

    @property
    @abstractmethod
    def last_frame(self) -> Frame | None:
        ...

    @abstractmethod
    def step(self, *, reference: Reference | None, manual: Wrench | None,
             horizontal: tuple[float, float, float]) -> Frame:
        """One control period."""

    @abstractmethod
    def set_controller(self, controller: ControlLaw, *, reference: Reference | None) -> None:
        """Switch controllers bumplessly (``engage`` with the applied wrench)."""

    @property
    @abstractmethod
    def sensor_status(self) -> SensorStatus:
        """The verdict on the last period's sensor packet (the failsafes read it)."""

    @property
    def sensor_faults(self) -> tuple[SensorFault, ...]:
        """The injected sensor faults, scheduled or active (none on a real vehicle)."""
        return ()

    def add_sensor_fault(self, fault: SensorFault) -> None:
        raise NotSupported(f"the {self.name} backend cannot inject sensor faults (the emulator can)")

    def clear_sensor_faults(self) -> None:
        raise NotSupported(f"the {self.name} backend cannot inject sensor faults (the emulator can)")

    def link_stats(self) -> LinkStats | None:
        """The hardware link's statistics after the last step (None: no link, the simulator)."""
        return None

    def set_output(self, *, armed: bool, estop: bool) -> None:
        """The supervisor's armed and e-stop state, for a backend that tells the power stage (every period)."""

    #: The vehicle's own modes a pilot may hand it to (``PUT /api/mode {"active": "vehicle"}``); none here.
    vehicle_modes: tuple[str, ...] = ()

    def set_vehicle_mode(self, name: str | None, *, sticks: tuple[float, float, float, float, float]) -> None:
        """Every period: the vehicle's own mode that flies (None: ours) and the pilot's sticks for it.

        ``sticks`` are (heave, pitch, surge, sway, yaw) in [-1, 1], heave positive down, pitch
        positive nose-up. A backend without :attr:`vehicle_modes` is never asked for one.
        """

    def take_vehicle_mode_change(self) -> tuple[str, str] | None:
        """A mode the vehicle entered by itself since the last call, once: (our name of it, why); else None.

        Its own failsafe (ArduSub's GCS or leak failsafe to ALT_HOLD or SURFACE) or a pilot's button
        on the vehicle's side: the supervisor then follows it (the ``vehicle`` state), so that our
        autopilot stops commanding. None on a backend whose vehicle has no modes of its own.
        """
        return None

    def arm_refusal(self) -> str | None:
        """Why the vehicle itself would refuse to arm now (its failsafe, its pre-arm text); None: it would not."""
        return None

    def take_arm_refusal(self) -> str | None:
        """The vehicle refused an arm command it was sent since the last call (its text), once; else None."""
        return None

    def wait_for_sample(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for the next sensor packet (paced backends only); True if one came."""
        return False

    def close(self) -> None:
        """Release the backend's devices, sockets and threads (the server is stopping)."""

    def add_impact(self, impact: Impact) -> None:
        raise NotSupported(f"the {self.name} backend cannot inject impacts")

    def add_buoyancy_change(self, change: BuoyancyChange) -> None:
        raise NotSupported(f"the {self.name} backend cannot change buoyancy")

    def zero_depth(self, offset_m: float) -> None:
        """Subtract ``offset_m`` from the sensor's depth from the next packet on [m] (the surface's reading)."""
        self.depth_offset_m = offset_m

    def reset(self, *, seed: int, controller: ControlLaw) -> None:
        raise NotSupported(f"the {self.name} backend cannot be reset")
