"""Test helpers for the missions tests: small layered networks and random routes through them.

Networks are built directly with networkx and the planner's ``AirwayNetwork``/``Route`` classes,
so builder tests do not depend on the planners. :func:`random_routes` draws a route as a walk:
airway steps to fresh positions (with random street-geometry shape points) and connector steps
to another layer on the spot.
"""

from __future__ import annotations

import math

import networkx as nx
from hypothesis import strategies as st
from pyproj import CRS, Transformer

from planner.fuzzy import Triangular
from planner.airspace.network import AirwayNetwork, Layer
from planner.search.routes import route_from_nodes
from missions.settings import MissionSettings

BASE_LAT, BASE_LON = 21.8818, -102.2916  # Aguascalientes, where the bundled scenarios are
#: Layer altitudes exactly representable as float32, as MAVLink carries them.
ALTITUDES = (30.0, 60.5, 100.0, 250.25)
SETTINGS = MissionSettings(cruise_speed_m_s=8.5, hover_speed_m_s=4.0, acceptance_radius_m=2.5,
                           corridor_half_width_m=12.0, geometry_tolerance_m=1.5, end="land")


def offset(lat: float, lon: float, east_m: float, north_m: float) -> tuple[float, float]:
    """A position ``east_m``/``north_m`` metres from ``(lat, lon)`` (small offsets, spherical)."""
    return (lat + north_m / 111_320.0, lon + east_m / (111_320.0 * math.cos(math.radians(lat))))


def network_from_walk(steps, layers=ALTITUDES[:3]):
    """``(AirwayNetwork, Route)`` for a walk of ``("airway", (east, north), shape_offsets)`` and
    ``("connector", layer_index)`` steps starting at the base point on layer 0."""
    layer_objects = [Layer(f"L{i}", altitude) for i, altitude in enumerate(layers)]
    graph = nx.DiGraph()
    position = (BASE_LAT, BASE_LON)
    gid, layer = 0, 0
    node = (layer_objects[layer].name, gid)
    graph.add_node(node, lat=position[0], lon=position[1], layer=node[0], ground_id=gid, closed=False)
    nodes = [node]
    for step in steps:
        if step[0] == "airway":
            _, (east, north), shape = step
            head_position = offset(*position, east, north)
            interior = [offset(*position, east * f + de, north * f + dn) for f, de, dn in shape]
            gid += 1
            head = (layer_objects[layer].name, gid)
            graph.add_node(head, lat=head_position[0], lon=head_position[1], layer=head[0], ground_id=gid,
                           closed=False)
            graph.add_edge(node, head, cost=Triangular(100.0, 10.0, 20.0), kind="airway", closed=False,
                           geometry=(position, *interior, head_position))
            position = head_position
        else:
            layer = step[1]
            head = (layer_objects[layer].name, gid)
            graph.add_node(head, lat=position[0], lon=position[1], layer=head[0], ground_id=gid, closed=False)
            graph.add_edge(node, head, cost=Triangular(15.0, 1.0, 2.0), kind="connector", closed=False,
                           geometry=(position, position))
        node = head
        nodes.append(node)
    network = AirwayNetwork(graph, layer_objects)
    return network, route_from_nodes(graph, "dijkstra", nodes)


@st.composite
def random_walks(draw, max_steps: int = 8, n_layers: int = 3):
    """Steps for :func:`network_from_walk`: no node is visited twice."""
    steps, layer, visited_here = [], 0, {0}
    for _ in range(draw(st.integers(0, max_steps))):
        free = [i for i in range(n_layers) if i not in visited_here]
        if free and draw(st.booleans()):
            layer = draw(st.sampled_from(free))
            visited_here.add(layer)
            steps.append(("connector", layer))
            continue
        east = draw(st.floats(-400, 400, allow_nan=False))
        north = draw(st.floats(-400, 400, allow_nan=False))
        shape = draw(st.lists(st.tuples(st.floats(0.05, 0.95), st.floats(-15, 15), st.floats(-15, 15)),
                              max_size=6))
        shape.sort()
        steps.append(("airway", (east, north), shape))
        visited_here = {layer}
    return steps


@st.composite
def random_routes(draw, **kwargs):
    """``(network, route)`` pairs from :func:`random_walks`."""
    return network_from_walk(draw(random_walks(**kwargs)))


def metric(points):
    """``(lat, lon)`` points in metres in the UTM zone of the base point: an oracle projection
    independent of the builder's azimuthal one."""
    utm = CRS.from_epsg(32613)  # UTM 13N covers Aguascalientes
    transformer = Transformer.from_crs("EPSG:4326", utm, always_xy=True)
    return [transformer.transform(lon, lat) for lat, lon in points]


#: A small scenario: a 3 x 3 grid on two layers joined by a connector at the centre, two drones.
SCENARIO = {
    "name": "missions-e2e",
    "layers": [{"name": "low", "altitude_m": 100}, {"name": "high", "altitude_m": 150}],
    "network": {
        "nodes": [{"id": f"n{i}", "lat": 21.88 + 0.001 * (i // 3), "lon": -102.29 + 0.001 * (i % 3)}
                  for i in range(9)],
        "arcs": [{"from": f"n{i}", "to": f"n{j}", "bidirectional": True}
                 for i in range(9) for j in range(9)
                 if i < j and ((j == i + 1 and j % 3) or j == i + 3)],
    },
    "connectors": [{"node": "n4", "from_layer": "low", "to_layer": "high", "cost": [5, 1, 1]}],
    "drones": [
        {"id": "px4-1", "system_id": 1, "origin": "n0", "destination": "n8", "layer": "low", "flavour": "px4"},
        {"id": "ap-2", "system_id": 2, "origin": "n2", "destination": "n6", "layer": "low", "flavour": "ardupilot"},
    ],
    "mission": {"cruise_speed_m_s": 9, "corridor_half_width_m": 15, "end": "land"},
}
