"""Frame sources and recorders: the synthetic scene, image sequences and MCAP."""
