"""Files shipped with uavgcs: the scenario catalogue and the sample recording."""
