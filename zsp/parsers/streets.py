"""``zsp streets``: the street-data file, its format, the highway filter and the output."""

from __future__ import annotations


from planner.airspace.options import FORMATS, HIGHWAY_PRESETS


def register(subparsers) -> None:
    """Add ``zsp streets`` to the ``zsp`` parser."""
    parser = subparsers.add_parser(
        "streets",
        help="import a street-data file and report what it kept and dropped",
        description="Import an OpenStreetMap (.osm, .osm.bz2, .osm.pbf), GeoJSON or OSMnx GraphML file "
                    "the way a scenario's \"network\": {\"file\": ...} does, and report the street "
                    "nodes and segments read, the intersections and arcs kept, the length, and what "
                    "--largest-scc dropped.",
        epilog="Example: zsp streets city.osm.pbf --highway main --largest-scc --bbox 24.93 60.16 24.96 60.18 "
               "--geojson > streets.geojson",
    )
    parser.add_argument("file", help="the street-data file")
    parser.add_argument("--format", choices=FORMATS, help="the file's format (default: from its name)")
    parser.add_argument("--highway", metavar="VALUE", nargs="+",
                        help=f"a preset ({', '.join(HIGHWAY_PRESETS)}) or the highway values to keep "
                             "(default: main for OSM, everything otherwise)")
    parser.add_argument("--largest-scc", action="store_true",
                        help="keep only the largest strongly connected component")
    parser.add_argument("--bbox", nargs=4, type=float, metavar=("WEST", "SOUTH", "EAST", "NORTH"),
                        help="keep only the streets inside this box (degrees), e.g. a district of a city file")
    output = parser.add_mutually_exclusive_group()
    output.add_argument("--json", action="store_true", help="print the import report as one JSON object")
    output.add_argument("--geojson", action="store_true",
                        help="print the imported network as GeoJSON (nodes as Points with their ids, arcs as "
                             "one-way LineStrings), e.g. to view it or to pick drone origins")
