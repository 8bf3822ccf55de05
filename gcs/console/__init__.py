"""The Textual operator console: `uavgcs console` and `uavgcs demo`."""
