"""The console's vehicle links: the in-process kinematic drone, or MAVSDK to a URL or the simulator.

The engine flies any `pipeline.vehicle.Vehicle`; the console also needs what the protocol leaves
out: connect, take off on the operator's word, land, say how the link is, and (for `--vehicle
sim`) start the simulated autopilot as a child process and make sure it is gone afterwards.
"""

from __future__ import annotations

from typing import Protocol

from gcs.sim.process import SimProcess
from gcs.vehicle_spec import KINEMATIC, SIM, check_vehicle_spec
from pipeline.errors import VehicleError
from pipeline.types import Command, CommandKind
from pipeline.vehicle import KinematicLimits, KinematicVehicle, Vehicle


class VehicleLink(Protocol):
    """A vehicle plus the operator's controls over it (read-only here, so each link may narrow
    the types: the kinematic link's vehicle is a KinematicVehicle, its fixed speed None)."""

    @property
    def vehicle(self) -> Vehicle: ...

    @property
    def name(self) -> str: ...

    @property
    def live(self) -> bool:
        """Runs on the wall clock: calls may block, the replay runs at `fixed_speed`."""
        ...

    @property
    def fixed_speed(self) -> float | None:
        """The replay speed the vehicle's clock imposes; None: any."""
        ...

    def connect(self) -> None: ...

    def take_off(self, altitude: float) -> None: ...

    def land(self) -> None: ...

    def status(self) -> str: ...

    def messages(self) -> list[str]: ...

    def safe_stop(self, how: str) -> str:
        """Leave the vehicle safe as the console stops: home ("return") or down ("land")."""
        ...

    def close(self) -> None: ...


class KinematicLink:
    """`--vehicle kinematic`: the in-process point-mass drone, always linked, on the mission
    clock."""

    name = "in-process"
    live = False
    fixed_speed = None

    def __init__(self, limits: KinematicLimits | None = None) -> None:
        self.vehicle = KinematicVehicle(limits)

    def connect(self) -> None:
        """Nothing to connect to: the drone lives in this process."""

    def take_off(self, altitude: float) -> None:
        self.vehicle.start(altitude)

    def land(self) -> None:
        self.vehicle.command(Command(CommandKind.LAND))

    def status(self) -> str:
        return "in-process"

    def messages(self) -> list[str]:
        return []

    def safe_stop(self, how: str) -> str:
        return "in-process drone: nothing to command"

    def close(self) -> None:
        self.vehicle.close()


class MavsdkLink:
    """`--vehicle URL` (PX4 SITL, a real drone) or the simulator: the MAVSDK vehicle link."""

    live = True

    def __init__(self, url: str, sim: SimProcess | None = None) -> None:
        from gcs.link.core import LinkConfig
        from gcs.link.mavsdk_vehicle import MavsdkVehicle

        self.url, self.sim = url, sim
        self.fixed_speed = sim.time_scale if sim else 1.0
        self.name = "sim" if sim else url
        self.vehicle = MavsdkVehicle(LinkConfig(url=url))
        self._connected = False
        self._landed = False
        self._failure: str | None = None

    def connect(self) -> None:
        self._failure = None
        if self.sim is not None and self.sim.exited():
            self._failure = "the simulator stopped"
            raise VehicleError(f"the simulated vehicle exited ({self.sim.returncode()})")
        try:
            self.vehicle.connect()
        except VehicleError:
            self._failure = "no answer"
            raise
        self._connected = True

    def take_off(self, altitude: float) -> None:
        self.vehicle.start(altitude)
        if self._landed:  # the operator's land holds until control is given back
            self.vehicle.resume()
            self._landed = False

    def land(self) -> None:
        self.vehicle.land()
        self._landed = True

    def status(self) -> str:
        if not self._connected:
            return f"not connected ({self._failure})" if self._failure else "connecting"
        return "connected" if self.vehicle.link_ok else "LOST"

    def messages(self) -> list[str]:
        return self.vehicle.events()  # MAVSDK's own warnings among them, once each

    def safe_stop(self, how: str) -> str:
        if not self._connected:
            return "not connected: nothing to command"
        return self.vehicle.safe_stop(how)

    def close(self) -> None:
        self.vehicle.close()
        if self.sim is not None:
            self.sim.stop()


def open_link(spec: str, time_scale: float = 1.0) -> VehicleLink:
    """`kinematic`, `sim` or a MAVSDK URL, as the --vehicle option says.

    The simulator runs its clock at `time_scale` (--time-scale); the replay then keeps pace.
    """
    check_vehicle_spec(spec)
    if spec == KINEMATIC:
        return KinematicLink()
    if spec == SIM:
        sim = SimProcess(time_scale=time_scale)
        try:
            sim.check_started()
            return MavsdkLink(sim.gcs_url, sim)
        except Exception:
            sim.stop()
            raise
    return MavsdkLink(spec)
