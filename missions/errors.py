"""Errors of the missions package.

::

    MissionError(Exception)
    ├── MissionValueError(MissionError, ValueError)   an item or mission that cannot exist
    ├── RouteError(MissionError, ValueError)          a route that cannot become a mission
    └── MissionFileError(MissionError, ValueError)    a .plan / WPL / GeoJSON file that cannot be read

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
