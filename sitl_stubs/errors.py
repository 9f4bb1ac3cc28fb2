"""Errors of the sitl_stubs package.

::

    SimError(Exception)
    ├── SimInputError(SimError, ValueError)        bad options for a peer, fleet or fault script
    │   └── FaultScriptError(SimInputError)        a fault script field out of range
    └── PeerError(SimError, RuntimeError)          a running peer cannot do what was asked
        └── PeerStartError(PeerError, OSError)     the socket could not be opened or bound

Messages name the option or field and the value, e.g.
``fault script: inbound.loss: 1.5 is not a probability in 0..1``.
"""


class SimError(Exception):
    """Base of every error raised by :mod:`sitl_stubs`."""


class SimInputError(SimError, ValueError):
    """Bad options for a simulated peer (flavour, port, fault script); the CLI exits 2."""


class FaultScriptError(SimInputError):
    """A fault script whose field is out of range; the message names the field and value."""


class PeerError(SimError, RuntimeError):
    """A peer used wrongly at run time (e.g. started twice, or asked about a system it lacks)."""


class PeerStartError(PeerError, OSError):
    """The peer's socket could not be opened or bound (port in use, bad address)."""
