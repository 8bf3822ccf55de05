"""The one `--vehicle` option: the in-process drone, the simulator, or a MAVSDK URL.

Every subcommand that flies (console, demo, fly) takes the same spellings (`gcs.cli.options`);
this module is light so that `--help` needs none of the vehicle stack.
"""

from __future__ import annotations

from pipeline.errors import VehicleError

KINEMATIC, SIM = "kinematic", "sim"
# What MAVSDK's add_any_connection accepts, said when a URL is refused (here or by MAVSDK)
URL_FORMS = (
    "accepted forms: udpin://IP:PORT (listen, as for PX4 SITL: udpin://0.0.0.0:14540), "
    "udpout://HOST:PORT (send to), tcpin://IP:PORT, tcpout://HOST:PORT, "
    "serial:///dev/ttyUSB0:57600"
)
_NETWORK = ("udpin", "udpout", "tcpin", "tcpout", "udp", "tcp")  # the last two: MAVSDK's old forms
_SERIAL = ("serial", "serial_flowcontrol")
VEHICLE_HELP = (
    "kinematic: the in-process drone; sim: start the simulated vehicle (stopped on exit); or a "
    "MAVSDK URL such as udpin://0.0.0.0:14540 for PX4 SITL"
)


def check_vehicle_spec(spec: str) -> None:
    """A VehicleError, listing the accepted forms, unless `spec` is kinematic, sim or a URL of a
    form MAVSDK takes (checked before anything heavy loads; MAVSDK checks the rest)."""
    if spec in (KINEMATIC, SIM):
        return
    scheme, sep, rest = spec.partition("://")
    if not sep:
        raise VehicleError(f"--vehicle {spec!r}: expected kinematic, sim or a URL; {URL_FORMS}")
    if scheme not in _NETWORK + _SERIAL:
        raise VehicleError(f"--vehicle {spec!r}: no such link {scheme}://; {URL_FORMS}")
    port = rest.rpartition(":")[2]
    if scheme in _NETWORK and not (port.isdigit() and 1 <= int(port) <= 65535):
        raise VehicleError(f"--vehicle {spec!r}: the port must be 1-65535; {URL_FORMS}")
