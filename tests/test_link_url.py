"""A vehicle URL MAVSDK refuses is one line that lists the forms it accepts."""

from __future__ import annotations

import pytest

from gcs.link.core import LinkConfig
from gcs.link.mavsdk_vehicle import MavsdkVehicle
from pipeline.errors import VehicleError


def test_an_invalid_url_lists_the_accepted_forms():
    vehicle = MavsdkVehicle(LinkConfig(url="nonsense", connect_timeout_s=1.0))
    try:
        with pytest.raises(VehicleError, match="accepted forms: udpin://") as caught:
            vehicle.connect()
    finally:
        vehicle.close()
    assert "\n" not in str(caught.value)
    for form in ("udpout://", "tcpin://", "serial://"):
        assert form in str(caught.value)
