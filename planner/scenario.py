"""Scenario files, the planner's part: layers, a street network, connectors, closures, uncertainty, flights.

:func:`load_scenario` reads a JSON file, a dict, or a bundled scenario by name, validates every field
the planner owns and builds the :class:`~planner.airspace.network.AirwayNetwork`. Any problem raises
:class:`~planner.errors.ScenarioError` whose message names the source, the field and the value, e.g.
``city.json: drones[3].layer: unknown layer 'mid'; layers are ['low', 'high']``. The format is
documented in docs/scenario.md.

Other packages own other fields of the same file (``missions`` the ``mission`` section, the
application the drones' links, system ids and flavours); they pass their field names as
``other_fields`` so that the planner leaves them to them and still refuses every unknown field.
"""

from __future__ import annotations

import json
from collections.abc import Collection, Hashable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import networkx as nx

from planner.airspace.areas import Area, area_closures, read_areas
from planner.catalog import scenario_path
from planner.airspace.connectors import ConnectorRule, parse_connector_rule, rule_connectors
from planner.airspace.headings import LAYERINGS, HeadingLayers, heading_connectors, sector_layers
from planner.flight.aircraft import BUNDLED, DEFAULT_AIRCRAFT, Aircraft
from planner.errors import ScenarioError, StreetDataError
from planner.fields import FieldReader, is_number, join, show
from planner.airspace.geo import geodesic_length
from planner.limits import (ARC_LENGTH, HEADING_OFFSET, LAYER_ALTITUDE, LAYER_SEPARATION_M, SEED_MAX, SPREAD_BETA,
                            drone_id_problem)
from planner.flight.model import Wind
from planner.flight.fields import (
    FlightSettings,
    check_elevation,
    parse_aircraft,
    parse_flight_settings,
    parse_wind,
    read_elevations,
)
from planner.airspace.network import (
    ALTITUDE_REFERENCES,
    AirwayNetwork,
    Closures,
    Connector,
    Layer,
    LayerArc,
    ProportionalSpreads,
    RandomSpreads,
    UncertaintyModel,
    build_airway_network,
    check_elevations,
)
from planner.airspace.streets import read_streets

__all__ = ["Drone", "Scenario", "ScenarioDocument", "load_scenario", "parse_scenario", "read_scenario_document"]

#: The fields of the file the planner owns: at the top level and in each drone.
TOP_FIELDS = frozenset({"name", "layers", "layering", "network", "connectors", "closed", "no_fly", "uncertainty",
                        "drones", "aircraft", "altitude_reference", "flight"})
DRONE_FIELDS = frozenset({"id", "origin", "destination", "layer", "aircraft"})


@dataclass(frozen=True, slots=True)
class Drone:
    """A flight to plan: ``origin``/``destination`` are ground ids on layer ``layer``, flown by a type
    of ``aircraft`` (a name in :attr:`Scenario.aircraft`)."""

    id: str
    origin: Hashable
    destination: Hashable
    layer: str
    aircraft: str = DEFAULT_AIRCRAFT


@dataclass(frozen=True, slots=True)
class Scenario:
    """The airspace (its network, no-fly volumes and winds per layer) and the flights to plan in it.

    ``aircraft`` holds every type a drone may name (the bundled ones and the scenario's), ``flight``
    the energy threshold, Dijkstra's objective and the default type.
    """

    name: str
    network: AirwayNetwork
    drones: tuple[Drone, ...]
    source: str
    no_fly: tuple[Area, ...] = ()
    aircraft: Mapping[str, Aircraft] = field(default_factory=lambda: dict(BUNDLED))
    winds: Mapping[str, Wind] = field(default_factory=dict)
    flight: FlightSettings = FlightSettings()

    def aircraft_of(self, drone: Drone) -> Aircraft:
        """The type that flies ``drone``."""
        return self.aircraft[drone.aircraft]


@dataclass(frozen=True, slots=True)
class ScenarioDocument:
    """A decoded scenario file: its JSON ``data``, the ``source`` errors name, the folder for relative files."""

    data: object
    source: str
    base_dir: Path | None = None


def read_scenario_document(spec: str | Path | Mapping | ScenarioDocument) -> ScenarioDocument:
    """Decode a scenario from a JSON file path, a dict, or the name of a bundled scenario (a decoded
    document is taken as it is: a bundled scenario changed in memory keeps its folder)."""
    if isinstance(spec, ScenarioDocument):
        return spec
    if isinstance(spec, Mapping):
        return ScenarioDocument(spec, "<scenario>")
    path = Path(spec)
    if not path.exists() and path.suffix.lower() != ".json" and len(path.parts) == 1:
        path = scenario_path(str(spec))
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark, as Windows editors write it, is fine
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text ({exc.reason})") from exc
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"{path}:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}") from exc
    return ScenarioDocument(data, str(path), path.parent)


def load_scenario(spec: str | Path | Mapping, *,
                  other_fields: Mapping[str, Collection[str]] | None = None) -> Scenario:
    """Load the planner's part of a scenario from a JSON file path, a dict, or a bundled scenario's name.

    ``other_fields`` names the fields other packages own: ``{"": top-level names, "drones": drone
    field names}``; they are left unread, every other unknown field is an error.
    """
    document = read_scenario_document(spec)
    return parse_scenario(document.data, document.source, document.base_dir, other_fields=other_fields)


def parse_scenario(data: object, source: str, base_dir: Path | None = None, *,
                   other_fields: Mapping[str, Collection[str]] | None = None) -> Scenario:
    """Validate a decoded scenario and build its network; ``base_dir`` resolves relative files."""
    other = other_fields or {}
    r = FieldReader(source)
    top = r.obj(data, "", TOP_FIELDS | set(other.get("", ())))
    name = r.get(top, "name", "", "string")
    layers, winds = _parse_layers(r, r.get(top, "layers", "", "array"))
    layer_names = [layer.name for layer in layers]
    reference = r.get(top, "altitude_reference", "", "string", "home")
    if reference not in ALTITUDE_REFERENCES:
        raise r.error("altitude_reference", f"expected one of {list(ALTITUDE_REFERENCES)}, got {reference!r}")
    ground, layer_arcs = _ground_network(r, r.get(top, "network", "", "object"), layer_names, base_dir)
    if reference == "amsl":
        _check_amsl(r, ground, layers)
    uncertainty = _parse_uncertainty(r, r.get(top, "uncertainty", "", "object", None))
    if isinstance(top.get("connectors"), dict):
        rule = parse_connector_rule(top["connectors"], source)
        connectors = rule_connectors(rule, ground, layers, uncertainty, source)
    else:
        rule = ConnectorRule()
        connectors = _parse_connectors(r, r.get(top, "connectors", "", "array", []), ground, layer_names)
    headings = _parse_layering(r, r.get(top, "layering", "", "object", None), layers)
    arc_layers = None
    if headings is not None:
        arc_layers = sector_layers(ground, layers, headings)
        connectors += heading_connectors(ground, layers, uncertainty, rule, connectors)
    closures = _parse_closures(r, r.get(top, "closed", "", "object", {}), ground, layer_names)
    no_fly = _no_fly_areas(r, top["no_fly"], base_dir) if "no_fly" in top else ()
    if no_fly:
        closures = closures | area_closures(ground, no_fly, layers, connectors)
    network = build_airway_network(ground, layers, connectors=connectors, layer_arcs=layer_arcs,
                                   arc_layers=arc_layers, closures=closures, uncertainty=uncertainty, altitude_reference=reference, volumes=no_fly)
    aircraft = parse_aircraft(r, top.get("aircraft"), layer_names)
    flight = parse_flight_settings(r, r.get(top, "flight", "", "object", None), aircraft)
    drones = _parse_drones(r, r.get(top, "drones", "", "array"), layer_names, DRONE_FIELDS | set(other.get("drones", ())),
                           aircraft, flight.default_aircraft)
    return Scenario(name=name, network=network, drones=drones, source=source, no_fly=no_fly, aircraft=aircraft,
                    winds=winds, flight=flight)



def _parse_layering(r: FieldReader, obj: dict | None, layers: tuple[Layer, ...]) -> HeadingLayers | None:
    """The ``layering`` object: ``None`` for per-drone layers (the default), else the heading sectors."""
    if obj is None:
        return None
    obj = r.obj(obj, "layering", {"by", "offset_deg"})
    by = r.get(obj, "by", "layering", "string")
    if by not in LAYERINGS:
        raise r.error("layering.by", f"expected one of {list(LAYERINGS)}, got {show(by)}")
    if by == "drone":
        if "offset_deg" in obj:
            raise r.error("layering.offset_deg", "only heading layers have sectors; per-drone layers take none")
        return None
    if len(layers) < 2:
        raise r.error("layering.by", f"heading layers need at least two layers, got {len(layers)}")
    return HeadingLayers(float(r.bounded(obj, "offset_deg", "layering", HEADING_OFFSET, 0.0)))


def _check_amsl(r: FieldReader, ground: nx.DiGraph, layers: tuple[Layer, ...]) -> None:
    """AMSL layers need every node's elevation, below every layer."""
    try:
        check_elevations(ground, layers)
    except ScenarioError as exc:
        raise r.error("altitude_reference", f"'amsl': {exc}") from None


def _parse_layers(r: FieldReader, items: list) -> tuple[tuple[Layer, ...], dict[str, Wind]]:
    if not items:
        raise r.error("layers", "at least one layer is needed")
    layers: list[Layer] = []
    winds: dict[str, Wind] = {}
    for i, item in enumerate(items):
        where = join("layers", i)
        obj = r.obj(item, where, {"name", "altitude_m", "wind"})
        name = r.get(obj, "name", where, "string")
        if any(layer.name == name for layer in layers):
            raise r.error(join(where, "name"), f"duplicate layer name {name!r}")
        altitude = r.bounded(obj, "altitude_m", where, LAYER_ALTITUDE)
        for other in layers:
            if abs(other.altitude_m - altitude) < LAYER_SEPARATION_M:
                raise r.error(join(where, "altitude_m"),
                              f"{altitude:g} m is within {LAYER_SEPARATION_M:g} m of layer {other.name!r} "
                              f"({other.altitude_m:g} m); layers are at least {LAYER_SEPARATION_M:g} m apart")
        layers.append(Layer(name, altitude))
        if "wind" in obj:
            winds[name] = parse_wind(r, obj["wind"], join(where, "wind"))
    return tuple(layers), winds


def _ground_network(
    r: FieldReader, network: dict, layer_names: list[str], base_dir: Path | None
) -> tuple[nx.DiGraph, list[LayerArc]]:
    """The ground network of ``network``: inline ``nodes``/``arcs`` or a street-data ``file``, with the
    ground elevations of an ``elevations`` file."""
    if "file" in network:
        ground, layer_arcs = _file_ground_network(r, network, base_dir), []
    else:
        obj = r.obj(network, "network", {"nodes", "arcs", "elevations"})
        ground, layer_arcs = _inline_ground_network(r, obj, layer_names)
    if "elevations" in network:
        path = _resolve(r, network["elevations"], "network.elevations", base_dir)
        for gid, elevation in read_elevations(r, network["elevations"], "network.elevations", ground, path).items():
            ground.nodes[gid]["elevation_m"] = elevation
    return ground, layer_arcs


def _resolve(r: FieldReader, value: object, where: str, base_dir: Path | None) -> Path:
    """A file named by the scenario, relative to the scenario file's directory."""
    path = Path(r.check(value, where, "string"))
    return path if path.is_absolute() or base_dir is None else base_dir / path


def _file_ground_network(r: FieldReader, network: dict, base_dir: Path | None) -> nx.DiGraph:
    """Import ``network.file`` (OSM, GeoJSON or GraphML) with the scenario's import options."""
    obj = r.obj(network, "network", {"file", "format", "highway", "largest_scc", "elevations", "bbox"})
    highway = obj.get("highway")
    if highway is not None and not isinstance(highway, str):
        for i, value in enumerate(r.check(highway, "network.highway", "array")):
            r.check(value, join("network.highway", i), "string")
    bbox = r.get(obj, "bbox", "network", "array", None)
    for i, value in enumerate(bbox or ()):
        r.check(value, join("network.bbox", i), "number")
    return read_streets(
        _resolve(r, obj["file"], "network.file", base_dir),
        format=r.get(obj, "format", "network", "string", None),
        highway=highway,
        largest_scc=r.get(obj, "largest_scc", "network", "bool", False),
        bbox=bbox,
    ).graph


def _no_fly_areas(r: FieldReader, value: object, base_dir: Path | None) -> tuple[Area, ...]:
    """The ``no_fly`` polygons: a GeoJSON file (relative to the scenario) or an inline FeatureCollection.

    A bad file's error names that file; a bad inline collection's names the scenario and ``no_fly``.
    """
    if not isinstance(value, dict):
        return read_areas(_resolve(r, value, "no_fly", base_dir))
    try:
        return read_areas(value)
    except StreetDataError as exc:
        raise r.error("no_fly", str(exc)) from exc


def _inline_ground_network(r: FieldReader, obj: dict, layer_names: list[str]) -> tuple[nx.DiGraph, list[LayerArc]]:
    ground = nx.DiGraph()
    for i, item in enumerate(r.get(obj, "nodes", "network", "array")):
        where = join("network.nodes", i)
        node = r.obj(item, where, {"id", "lat", "lon", "elevation_m"})
        gid = r.get(node, "id", where, "node_id")
        if gid in ground:
            raise r.error(join(where, "id"), f"duplicate node id {gid!r}")
        lat, lon = r.get(node, "lat", where, "number"), r.get(node, "lon", where, "number")
        if not -90 <= lat <= 90:
            raise r.error(join(where, "lat"), f"latitude must be in [-90, 90], got {lat!r}")
        if not -180 <= lon <= 180:
            raise r.error(join(where, "lon"), f"longitude must be in [-180, 180], got {lon!r}")
        ground.add_node(gid, lat=lat, lon=lon, **({"elevation_m": check_elevation(r, node["elevation_m"],
                                                                                  join(where, "elevation_m"))}
                                                  if "elevation_m" in node else {}))

    layer_arcs: list[LayerArc] = []
    seen: dict[tuple, str] = {}
    for i, item in enumerate(r.get(obj, "arcs", "network", "array")):
        where = join("network.arcs", i)
        arc = r.obj(item, where, {"from", "to", "cost", "length_m", "layer", "bidirectional"})
        tail = r.node(r.get(arc, "from", where, "node_id"), join(where, "from"), ground)
        head = r.node(r.get(arc, "to", where, "node_id"), join(where, "to"), ground)
        if tail == head:
            raise r.error(where, f"an arc needs two different nodes, got {tail!r} twice")
        cost = r.cost(arc["cost"], join(where, "cost")) if "cost" in arc else None
        length = r.bounded(arc, "length_m", where, ARC_LENGTH, None)
        layer = r.layer(arc["layer"], join(where, "layer"), layer_names) if "layer" in arc else None
        ends = [(tail, head)] + ([(head, tail)] if r.get(arc, "bidirectional", where, "bool", False) else [])
        for u, v in ends:
            key = (layer, u, v)
            if key in seen:
                raise r.error(where, f"arc {u!r}->{v!r} already defined by {seen[key]}")
            seen[key] = where
            a, b = ground.nodes[u], ground.nodes[v]
            geometry = ((a["lat"], a["lon"]), (b["lat"], b["lon"]))
            length_m = length if length is not None else geodesic_length(geometry)
            if layer is None:
                ground.add_edge(u, v, length_m=length_m, geometry=geometry,
                                **({} if cost is None else {"cost": cost}))
            else:
                layer_arcs.append(LayerArc(layer, u, v, length_m, geometry, cost))
    return ground, layer_arcs


def _parse_connectors(r: FieldReader, items: list, ground: nx.DiGraph, layer_names: list[str]) -> list[Connector]:
    connectors = []
    for i, item in enumerate(items):
        where = join("connectors", i)
        obj = r.obj(item, where, {"node", "from_layer", "to_layer", "cost", "bidirectional"})
        node = r.node(r.get(obj, "node", where, "node_id"), join(where, "node"), ground)
        low = r.layer(r.get(obj, "from_layer", where, "string"), join(where, "from_layer"), layer_names)
        high = r.layer(r.get(obj, "to_layer", where, "string"), join(where, "to_layer"), layer_names)
        if low == high:
            raise r.error(join(where, "to_layer"), f"a connector joins two different layers, got {low!r} twice")
        cost = r.cost(r.get(obj, "cost", where, "array"), join(where, "cost"))
        connectors.append(Connector(node, low, high, cost, r.get(obj, "bidirectional", where, "bool", True)))
    return connectors


def _parse_closures(r: FieldReader, obj: dict, ground: nx.DiGraph, layer_names: list[str]) -> Closures:
    obj = r.obj(obj, "closed", {"nodes", "arcs"})
    nodes, arcs = set(), set()
    for i, item in enumerate(r.get(obj, "nodes", "closed", "array", [])):
        where = join("closed.nodes", i)
        if isinstance(item, dict):
            entry = r.obj(item, where, {"id", "layer"})
            layer = r.layer(entry["layer"], join(where, "layer"), layer_names) if "layer" in entry else None
            nodes.add((layer, r.node(r.get(entry, "id", where, "node_id"), join(where, "id"), ground)))
        else:
            nodes.add((None, r.node(item, where, ground)))
    for i, item in enumerate(r.get(obj, "arcs", "closed", "array", [])):
        where = join("closed.arcs", i)
        entry = r.obj(item, where, {"from", "to", "layer", "bidirectional"})
        tail = r.node(r.get(entry, "from", where, "node_id"), join(where, "from"), ground)
        head = r.node(r.get(entry, "to", where, "node_id"), join(where, "to"), ground)
        layer = r.layer(entry["layer"], join(where, "layer"), layer_names) if "layer" in entry else None
        arcs.add((layer, tail, head))
        if r.get(entry, "bidirectional", where, "bool", False):
            arcs.add((layer, head, tail))
    return Closures(nodes=frozenset(nodes), arcs=frozenset(arcs))


def _parse_uncertainty(r: FieldReader, obj: dict | None) -> UncertaintyModel:
    if obj is None:
        return RandomSpreads()
    model = r.get(r.obj(obj, "uncertainty", {"model", "seed", "alpha", "beta"}), "model", "uncertainty", "string")
    seed = r.get(obj, "seed", "uncertainty", "integer", 0)
    if not 0 <= seed <= SEED_MAX:
        raise r.error("uncertainty.seed", f"a seed is an integer from 0 to 2**63 - 1, got {seed!r}")
    if model == "random":
        ranges = {}
        for key, default in (("alpha", (0.0, 0.3)), ("beta", (0.0, 0.6))):
            where = join("uncertainty", key)
            value = r.get(obj, key, "uncertainty", "array", list(default))
            if len(value) != 2 or not all(is_number(x) for x in value) or not 0 <= value[0] <= value[1]:
                raise r.error(where, f"expected [low, high] with 0 <= low <= high, got {show(value)}")
            ranges[key] = (float(value[0]), float(value[1]))
        if ranges["alpha"][1] > 1:
            raise r.error("uncertainty.alpha", f"alpha above 1 gives negative lower bounds, got {show(obj['alpha'])}")
        if not SPREAD_BETA.admits(ranges["beta"][1]):
            raise r.error("uncertainty.beta", f"must be within {SPREAD_BETA}, got {show(obj['beta'])}")
        return RandomSpreads(seed=seed, **ranges)
    if model == "proportional":
        alpha = r.positive(obj, "alpha", "uncertainty", 0.1, zero=True)
        if alpha > 1:
            raise r.error("uncertainty.alpha", f"alpha above 1 gives negative lower bounds, got {alpha!r}")
        return ProportionalSpreads(alpha=alpha, beta=r.bounded(obj, "beta", "uncertainty", SPREAD_BETA, 0.2))
    raise r.error("uncertainty.model", f"unknown model {model!r}; models are ['random', 'proportional']")


def _parse_drones(r: FieldReader, items: list, layer_names: list[str], allowed: set[str],
                  aircraft: Mapping[str, Aircraft], default_aircraft: str) -> tuple[Drone, ...]:
    drones: list[Drone] = []
    seen: dict[str, tuple[int, str]] = {}      # case-folded id -> (index, id) of the drone first giving it
    for i, item in enumerate(items):
        where = join("drones", i)
        obj = r.obj(item, where, allowed)
        drone_id = r.get(obj, "id", where, "string")
        problem = drone_id_problem(drone_id)
        if problem:
            raise r.error(join(where, "id"), f"{problem}, got {show(drone_id)}")
        first, other = seen.setdefault(drone_id.lower(), (i, drone_id))
        if first != i:
            raise r.error(join(where, "id"), f"duplicate drone id {drone_id!r}" + (
                "" if other == drone_id else f" ({other!r} names the same files where case is ignored)"))
        layer = r.layer(obj["layer"], join(where, "layer"), layer_names) if "layer" in obj else layer_names[0]
        kind = r.get(obj, "aircraft", where, "string", default_aircraft)
        if kind not in aircraft:
            raise r.error(join(where, "aircraft"), f"unknown aircraft {kind!r}; types are {sorted(aircraft)}")
        drones.append(Drone(
            id=drone_id,
            origin=r.get(obj, "origin", where, "node_id"), destination=r.get(obj, "destination", where, "node_id"),
            layer=layer, aircraft=kind,
        ))
    return tuple(drones)
