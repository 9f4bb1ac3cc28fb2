"""The street import's choices the command line offers: plain constants, cheap to import
(:mod:`planner.airspace.streets` takes them from here)."""

__all__ = ["FORMATS", "HIGHWAY_PRESETS"]

_MAIN = ("motorway", "trunk", "primary", "secondary", "tertiary")
#: Named ``highway`` filters: ``main`` (the default for OSM files) and ``drive`` (every public road
#: a car may use, like OSMnx's "drive" network without its service roads).
HIGHWAY_PRESETS: dict[str, frozenset[str]] = {
    "main": frozenset(_MAIN + tuple(f"{kind}_link" for kind in _MAIN)),
}
HIGHWAY_PRESETS["drive"] = HIGHWAY_PRESETS["main"] | {
    "unclassified", "residential", "living_street", "road",
}

#: The street-data formats :func:`planner.airspace.streets.read_streets` reads.
FORMATS = ("osm", "geojson", "graphml")
