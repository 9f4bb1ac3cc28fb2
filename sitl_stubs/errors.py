"""Errors of the sitl_stubs package (placeholder tree; the sitl_stubs issue fills it in).

::

    SimError(Exception)
    └── SimInputError(SimError, ValueError)   bad options for a peer or fleet
"""


class SimError(Exception):
    """Base of every error raised by :mod:`sitl_stubs`."""


class SimInputError(SimError, ValueError):
    """Bad options for a simulated peer (flavour, port, fault script); the CLI exits 2."""
