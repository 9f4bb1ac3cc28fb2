"""Errors of the gateway package (placeholder tree; the gateway issue fills it in).

::

    GatewayError(Exception)
    └── GatewayInputError(GatewayError, ValueError)   bad input from the user: URL, key, file
"""


class GatewayError(Exception):
    """Base of every error raised by :mod:`gateway`."""


class GatewayInputError(GatewayError, ValueError):
    """Bad input from the user (connection URL, signing key, file); the CLI exits 2."""
