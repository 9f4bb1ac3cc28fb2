"""Errors of the missions package.

::

    MissionError(Exception)
    ├── MissionValueError(MissionError, ValueError)   an item or mission that cannot exist
    ├── RouteError(MissionError, ValueError)          a route that cannot become a mission
    └── MissionFileError(MissionError, ValueError)    a .plan / WPL / GeoJSON file that cannot be read
        └── IntentRefused(MissionFileError)           one drone's operational intent that F3548 cannot carry

Messages name the place (file and line or field) and the value.
"""


class MissionError(Exception):
    """Base of every error raised by :mod:`missions`."""


class MissionValueError(MissionError, ValueError):
    """A mission item or mission whose fields are invalid."""


class RouteError(MissionError, ValueError):
    """A planned route that cannot be turned into a mission."""


class MissionFileError(MissionError, ValueError):
    """A mission file that cannot be read or written; the message names file and line or field."""


class IntentRefused(MissionFileError):
    """One placed drone's operational intent that cannot be made (over F3548-21's vertex limit, a geoid too
    steep under one volume): the drone's alone, not its plan's or its input's."""
