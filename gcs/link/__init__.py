"""The MAVSDK vehicle link: the engine's Vehicle protocol over MAVLink."""
