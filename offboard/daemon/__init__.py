"""The offboard daemon: MAVLink link to PX4/ArduPilot, state assembly, sequencing, the loop, safety."""
