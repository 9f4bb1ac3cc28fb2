"""A scripted in-process MAVLink autopilot peer (ArduPilot- and PX4-like) with fault injection."""
