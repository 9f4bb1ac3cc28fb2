"""The simulated vehicles' choices the command line offers: plain constants, cheap to import
(:mod:`sitl_stubs.behaviours` and :mod:`sitl_stubs.peer` check theirs against them)."""

__all__ = ["FLAVOURS", "TRANSPORTS", "SPEEDUPS"]

#: The autopilot behaviours ``zsp sim --flavour`` offers (:data:`sitl_stubs.behaviours.PRESETS`).
FLAVOURS = ("ardupilot", "px4")
#: The socket types a simulated vehicle serves on.
TRANSPORTS = ("udp", "tcp")
#: How much faster than real time a simulated vehicle's clock may run (ArduPilot SITL's ``--speedup``).
SPEEDUPS = (1.0, 1000.0)
