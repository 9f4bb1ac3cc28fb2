"""``zsp scenarios``: table or JSON."""

from __future__ import annotations


def register(subparsers) -> None:
    """Add ``zsp scenarios`` to the ``zsp`` parser."""
    parser = subparsers.add_parser(
        "scenarios",
        help="list the bundled scenarios with their sizes",
        description="List the bundled scenarios (real OpenStreetMap street networks): layers, airway "
                    "nodes and arcs, connector arcs, closed arcs and drones. Plan one with "
                    "`zsp plan NAME`.",
        epilog="Example: zsp scenarios --json",
    )
    parser.add_argument("--json", action="store_true", help="print the list as one JSON array")
