"""``zsp streets``: import a street-data file as a scenario would and report what it kept and dropped."""

from __future__ import annotations

import argparse
import dataclasses
import json

from planner.airspace.streets import HIGHWAY_PRESETS, read_streets, to_geojson
from zsp import console


def run(args: argparse.Namespace) -> int:
    highway = args.highway
    if highway and len(highway) == 1 and highway[0] in HIGHWAY_PRESETS:
        highway = highway[0]
    graph, report = read_streets(args.file, format=args.format, highway=highway, largest_scc=args.largest_scc,
                                 bbox=args.bbox)
    if args.geojson:
        print(json.dumps(to_geojson(graph)))
    else:
        print(json.dumps(dataclasses.asdict(report)) if args.json else report.summary())
    return console.EXIT_OK
