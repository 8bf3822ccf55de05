"""The one `--vehicle` option: the in-process drone, the simulator, or a MAVSDK URL.

Every subcommand that flies (console, demo, fly) takes the same spellings (`gcs.cli.options`);
this module is light so that `--help` needs none of the vehicle stack.
"""

from __future__ import annotations

from pipeline.errors import VehicleError

KINEMATIC, SIM = "kinematic", "sim"
VEHICLE_HELP = (
    "kinematic: the in-process drone; sim: start the simulated vehicle (stopped on exit); or a "
    "MAVSDK URL such as udpin://0.0.0.0:14540 for PX4 SITL"
)


def check_vehicle_spec(spec: str) -> None:
    """A VehicleError unless `spec` is kinematic, sim or a URL."""
    if spec not in (KINEMATIC, SIM) and "://" not in spec:
        raise VehicleError(f"--vehicle {spec!r}: expected kinematic, sim or a MAVSDK URL")
