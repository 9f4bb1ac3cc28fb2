"""Errors of the gateway package.

::

    GatewayError(Exception)
    ├── GatewayInputError(GatewayError, ValueError)        bad input from the user: URL, key, file, drone
    ├── LocalProtocolError(GatewayError, RuntimeError)     our side misused a machine (a bug of the caller)
    ├── RemoteProtocolError(GatewayError)                  the vehicle broke the MAVLink protocol
    │   └── MalformedMessage(RemoteProtocolError, ValueError)  a received message whose fields cannot exist
    ├── LinkError(GatewayError, ConnectionError)           the transport: cannot open, lost, signing
    │   └── DroneNotFound(LinkError, TimeoutError)         no HEARTBEAT from that system id in time
    └── TransferFailed(GatewayError)                       an operation ended in a Result other than SUCCESS
        └── VehicleProtocolError(TransferFailed, RemoteProtocolError)   ... because the vehicle broke the
                                                           protocol (Result.PROTOCOL_ERROR: an early ACCEPTED,
                                                           a request beyond the count)

As in h11, *local* misuse (asking a finished machine to go on) and *remote*
misbehaviour (an early ``ACCEPTED``, a request beyond the count) are different
classes. An expected vehicle outcome (``DENIED``, ``NO_SPACE``, a timeout) is not
an exception class of its own: it is a :class:`gateway.protocol.Result` carried by
:class:`TransferFailed` together with the drone and a readable message.
"""

from __future__ import annotations

from typing import Any


class GatewayError(Exception):
    """Base of every error raised by :mod:`gateway`."""


class GatewayInputError(GatewayError, ValueError):
    """Bad input from the user (connection URL, signing key, file); the CLI exits 2."""


class LocalProtocolError(GatewayError, RuntimeError):
    """Our side used a protocol machine wrongly (e.g. fed a finished transfer)."""


class RemoteProtocolError(GatewayError):
    """The vehicle sent something the MAVLink mission protocol does not allow."""


class MalformedMessage(RemoteProtocolError, ValueError):
    """A received message whose fields cannot exist (e.g. ``current=7`` in an item)."""


class LinkError(GatewayError, ConnectionError):
    """The MAVLink connection cannot be opened or was lost."""


class DroneNotFound(LinkError, TimeoutError):
    """No HEARTBEAT of the wanted system id arrived before the deadline."""


class TransferFailed(GatewayError):
    """An upload, download, verify or clear of one drone ended without success.

    ``drone`` names the drone (its id, or ``system N``), ``result`` is the
    :class:`gateway.protocol.Result`, ``str(error)`` the readable reason.
    ``TransferFailed(...)`` with ``Result.PROTOCOL_ERROR`` builds a
    :class:`VehicleProtocolError`, so callers can tell the vehicle's fault apart.
    """

    def __new__(cls, drone: str, result: Any, message: str):
        if cls is TransferFailed and getattr(result, "name", None) == "PROTOCOL_ERROR":
            cls = VehicleProtocolError
        return super().__new__(cls, drone, result, message)

    def __init__(self, drone: str, result: Any, message: str) -> None:
        super().__init__(message)
        self.drone = drone
        self.result = result

    def __reduce__(self):  # keep it picklable across processes
        return (type(self), (self.drone, self.result, str(self)))


class VehicleProtocolError(TransferFailed, RemoteProtocolError):
    """A transfer failed because the vehicle broke the mission protocol."""
