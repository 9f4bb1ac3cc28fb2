"""Pictures of a planned scenario: the airway map, the cost uncertainty and altitude profiles.

Three figures, each a :class:`matplotlib.figure.Figure` built without pyplot (Agg, no display) so
tests can inspect the artists and nothing leaks between calls:

- :func:`airway_map` — streets, each layer's airway in its own colour, connectors, closed arcs and
  nodes, no-fly areas, each drone's chosen route (solid) and its other non-dominated routes
  (dashed), origins and destinations, a scale bar and a north arrow, in a local azimuthal
  equidistant projection (metres, north up) centred on the network.
- :func:`uncertainty_figure` — for every drone with several non-dominated routes, their membership
  functions on one axis, labelled with their possibility degrees, the crisp baseline cost marked.
- :func:`energy_figure` — for every drone with several routes, the membership functions of their
  fuzzy energies against the usable battery capacity, labelled with Poss and Nec(E ≤ C).
- :func:`altitude_profile` — distance flown against altitude for a drone's routes; from the mission
  items when the caller passes missions (what the drone really flies), else from the route, from
  the ground and back to it over a ground line (the elevation AMSL on an AMSL network); given
  the drone's aircraft, a second panel puts the chosen route's altitude against the fuzzy time
  (most possible, and the earliest and latest the flight model allows).

Artists carry a ``gid`` (``route:<drone>``, ``alternative:<drone>:<rank>``, ``triangle:<drone>:<rank>``,
``origins``, ``destinations``, ``scale-bar``, ``ground:<drone>`` …) so a test can find what a picture claims to show.
:func:`render_all` writes every picture as PNG, each file atomically.

It sits in the application because it draws what :mod:`missions` builds from what the planner
plans (``zsp plot`` and ``zsp demo`` use it).
"""

from __future__ import annotations

import io
import math
import os
import re
import textwrap
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import patheffects
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, PathPatch
from matplotlib.path import Path as MplPath
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

from missions._files import write_atomically
from missions.items import Command, Flavour, Frame
from planner.catalog import scenario_names, scenario_path
from planner.errors import RoutingError
from planner.airspace.geo import LocalProjection, geodesic_distances
from planner.flight.fields import FlightSettings
from planner.flight.flown import mission_times
from planner.flight.model import leg_times
from zsp.argtypes import ROUTE_SPEC
from zsp.jobs import mission_builder
from zsp.scenario import Scenario

#: Airway colours, one per layer in scenario order (light, so routes drawn on top stand out).
LAYER_COLOURS = ("#fdd49e", "#bcbddc", "#a1d99b", "#fcc5c0", "#9ecae1", "#d9d9d9")
#: Route colours, one per drone in plan order (dark, so they stand out on the light airways).
ROUTE_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#ff7f0e",
                 "#bcbd22", "#393b79", "#637939", "#843c39", "#7b4173", "#3182bd", "#e6550d", "#31a354")
STREET_COLOUR = "#d9d9d9"
CLOSED_COLOUR = "#cb181d"
NO_FLY_COLOUR = "#fcbba1"
DPI = 150
#: Attribution of OpenStreetMap-derived street data (ODbL 1.0), written on the map.
OSM_CREDIT = "Street data © OpenStreetMap contributors, ODbL"
#: Above this many routed drones the map does not write their ids (they would cover the streets).
MAX_LABELLED_DRONES = 20
#: The uncertainty picture shows at most this many drones (the most uncertain): 4 rows of 3.
MAX_UNCERTAINTY_DRONES = 12

#: Frames whose altitudes are above mean sea level.
_AMSL_FRAMES = frozenset({Frame.GLOBAL, Frame.GLOBAL_INT})
#: A flown point this close (metres) to a route node is over that node (missions keep 1e-7°, ~1 cm).
NODE_MATCH_M = 1.0
GROUND_COLOUR = "#8c6d31"
GROUND_FILL = "#e7dcc3"

#: MAV_CMD values whose item has a position the vehicle flies to (x/y lat/lon, z altitude).
_NAV_COMMANDS = frozenset({
    Command.NAV_WAYPOINT, Command.NAV_TAKEOFF, Command.NAV_LOITER_TO_ALT,
    Command.NAV_LOITER_TIME, Command.NAV_LOITER_UNLIM, Command.NAV_LAND,
})


# --------------------------------------------------------------------------------------------
# geometry helpers


def map_projection(network: Any) -> LocalProjection:
    """The map's projection: centred on the middle of the network's bounding box (north up, metres)."""
    return LocalProjection.around((data["lat"], data["lon"]) for _, data in network.graph.nodes(data=True))


def route_geometry(network: Any, nodes: Sequence[Any]) -> list[tuple[float, float, float]]:
    """The ``(lat, lon, altitude_m)`` polyline a route follows, street geometry included.

    A connector between layers keeps its position and changes altitude: a vertical step.
    """
    graph = network.graph
    first = graph.nodes[nodes[0]]
    points = [(first["lat"], first["lon"], network.altitude(first["layer"]))]
    for tail, head in zip(nodes, nodes[1:]):
        altitude = network.altitude(graph.nodes[head]["layer"])
        geometry = graph.edges[tail, head]["geometry"]
        if graph.edges[tail, head]["kind"] == "connector":
            points.append((geometry[-1][0], geometry[-1][1], altitude))
        else:
            points.extend((lat, lon, altitude) for lat, lon in geometry[1:])
    return points


def mission_flight(mission: Any) -> list[tuple[float, float, float]]:
    """The ``(lat, lon, altitude_m)`` points a vehicle flies through for a mission, from home.

    Starts on the ground at home, then every positional navigation item in order (an item with no
    position — x = y = 0, as a takeoff may have — stays where the vehicle is). A landing flies to
    its position at the current altitude and descends to the ground; return-to-launch does the
    same at home. Altitudes are in the mission's own reference: a mission in an AMSL frame
    (``MAV_FRAME_GLOBAL[_INT]``, what an AMSL network's missions use) takes off from home's
    altitude (``Home.alt``, the ground elevation there) and lands at its landing item's altitude
    (the ground level at the landing, as ``MAV_CMD_NAV_LAND`` gives it); one relative to home
    takes off from and lands at 0.
    """
    home = mission.home
    amsl = any(item.frame in _AMSL_FRAMES for item in mission.real_items if item.command in _NAV_COMMANDS)
    ground = float(home.alt) if amsl else 0.0
    points = [(home.lat, home.lon, ground)]
    for item in mission.real_items:
        lat, lon, altitude = points[-1]
        if item.command == Command.NAV_RETURN_TO_LAUNCH:
            points += [(home.lat, home.lon, altitude), (home.lat, home.lon, ground)]
        elif item.command in _NAV_COMMANDS and item.is_global:
            if item.x or item.y:
                lat, lon = item.lat, item.lon
            if item.command == Command.NAV_LAND:
                points += [(lat, lon, altitude), (lat, lon, float(item.z) if item.frame in _AMSL_FRAMES else 0.0)]
            else:
                points.append((lat, lon, item.z))
    return points


def ground_under(network: Any, nodes: Iterable[Any], points: Sequence[tuple[float, float, float]],
                 distance: np.ndarray) -> np.ndarray:
    """The ground (``network.ground``: 0 for ``"home"``, the elevation AMSL for ``"amsl"``) under each point.

    A point within :data:`NODE_MATCH_M` of one of ``nodes`` (the route's, the way back's) is over
    that node and gets its ground; the ground between two such points (a street's shape points, a
    straight return to launch) is drawn straight between theirs, by ``distance`` along the flight.
    """
    grounds: dict[Any, tuple[tuple[float, float], float]] = {}
    for node in nodes:
        data = network.graph.nodes[node]
        grounds.setdefault(data.get("ground_id", node), ((data["lat"], data["lon"]), float(network.ground(node))))
    if not grounds or not points:
        return np.zeros(len(points))
    positions = [position for position, _ in grounds.values()]
    projection = LocalProjection.around(positions)
    node_xy = projection.to_xy(positions)
    point_xy = projection.to_xy([p[:2] for p in points])
    gaps = np.hypot(*(point_xy[:, None, :] - node_xy[None, :, :]).transpose(2, 0, 1))
    nearest = gaps.argmin(axis=1)
    over = gaps[np.arange(len(points)), nearest] <= NODE_MATCH_M
    levels = np.array([level for _, level in grounds.values()])
    if not over.any():
        return np.full(len(points), levels.min())
    return np.interp(distance, distance[over], levels[nearest[over]])


def distance_along(points: Sequence[tuple[float, float, float]]) -> np.ndarray:
    """Cumulative geodesic ground distance in metres at each ``(lat, lon, …)`` point."""
    if len(points) < 2:
        return np.zeros(len(points))
    return np.concatenate([[0.0], np.cumsum(geodesic_distances(points))])


def _nice_length(span_m: float) -> float:
    """A round scale-bar length (1, 2 or 5 × 10^k metres) of about a fifth of ``span_m``."""
    target = max(span_m / 5, 1.0)
    power = 10 ** math.floor(math.log10(target))
    return max(step * power for step in (1, 2, 5) if step * power <= target)


def _fuzzy_vertices(cost: Any) -> tuple[list[float], list[float]]:
    """Polyline of a triangular or trapezoidal membership function: ``(xs, memberships)``."""
    return list(cost.corners), [0.0, 1.0, 1.0, 0.0]


# --------------------------------------------------------------------------------------------
# which routes a picture shows


@dataclass(frozen=True)
class ShownRoutes:
    """One drone's chosen route and its other non-dominated routes (the alternatives)."""

    chosen: Any
    chosen_label: str
    alternatives: tuple[Any, ...]


def shown_routes(plan: Any, spec: str = "dijkstra") -> ShownRoutes | None:
    """The route ``spec`` picks for a drone and the Pareto routes with another path.

    None when the drone could not be planned or has no such route (a Pareto rank beyond its set).
    """
    if plan.error is not None:
        return None
    try:
        chosen = plan.route(spec)
    except RoutingError:
        if not ROUTE_SPEC.fullmatch(spec):
            raise
        return None
    alternatives = tuple(r for r in plan.pareto if tuple(r.nodes) != tuple(chosen.nodes))
    return ShownRoutes(chosen, spec, alternatives)


def _route_label(route: Any) -> str:
    return f"pareto:{route.rank}" if route.kind == "pareto" else route.kind


def _rank_colour(rank: int, count: int) -> Any:
    """The colour of the Pareto route of ``rank`` among ``count``, shared by every picture."""
    from matplotlib import colormaps

    return colormaps["viridis"]((rank - 1) / max(count - 1, 1) * 0.85)


def _drone_colours(plans: Sequence[Any]) -> dict[Any, str]:
    return {plan.drone.id: ROUTE_COLOURS[i % len(ROUTE_COLOURS)] for i, plan in enumerate(plans)}


def _new_figure(width: float, height: float) -> Figure:
    figure = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


# --------------------------------------------------------------------------------------------
# the airway map


def airway_map(network: Any, plans: Sequence[Any] = (), *, no_fly: Iterable[Any] = (),
               route: str = "dijkstra", name: str | None = None, credit: str | None = None) -> Figure:
    """The airway map of ``network`` with each drone's ``route`` and its alternatives.

    ``no_fly`` holds the scenario's :class:`~planner.airspace.areas.Area` volumes, drawn hatched: those that
    reach every altitude red, those with a ceiling (closing only the lower layers) amber; ``name`` (the
    scenario's) is the caption; ``credit`` (the street data's attribution, see :func:`data_credit`)
    is written in the map's corner.
    """
    projection = map_projection(network)
    graph = network.graph
    streets, by_layer, closed, connectors = {}, {layer.name: [] for layer in network.layers}, {}, {}
    for tail, head, data in graph.edges(data=True):
        if data["kind"] == "connector":
            connectors.setdefault(tail[1], data["geometry"][0])
            continue
        xy = projection.to_xy(data["geometry"])
        streets.setdefault(frozenset((tail[1], head[1])), xy)
        if data["closed"]:  # once per street: its directions and layers, dotted each from its own tail, look solid
            closed.setdefault(min(tuple(data["geometry"]), tuple(data["geometry"][::-1])), xy)
        else:
            by_layer[graph.nodes[tail]["layer"]].append(xy)

    extent = np.concatenate(list(streets.values()) or [np.zeros((1, 2))])
    width, height = np.ptp(extent, axis=0) + 1.0
    figure = _new_figure(11.0, max(7.4 * min(height / width, 1.4) + 1.3, 4.0))
    ax = figure.add_subplot()
    ax.set_aspect("equal", adjustable="datalim")
    handles: list[Any] = []

    # Dense networks get thinner lines so the streets stay apart.
    scale = float(np.clip(math.sqrt(250 / max(len(streets), 1)), 0.45, 1.0))
    ax.add_collection(LineCollection(list(streets.values()), colors=STREET_COLOUR, linewidths=5.5 * scale,
                                     capstyle="round", joinstyle="round", zorder=1, gid="streets"))
    handles.append(Line2D([], [], color=STREET_COLOUR, lw=5.5, label="street"))
    count = len(network.layers)
    for index, layer in enumerate(network.layers):
        colour = LAYER_COLOURS[index % len(LAYER_COLOURS)]
        # Layers share the street geometry: the lower ones are drawn wider so every layer shows.
        lw = scale * (1.2 + 2.4 * (count - 1 - index) / (count - 1) if count > 1 else 2.4)
        ax.add_collection(LineCollection(by_layer[layer.name], colors=colour, linewidths=lw, capstyle="round",
                                         zorder=2 + index / 10, gid=f"airway:{layer.name}"))
        handles.append(Line2D([], [], color=colour, lw=3.5, label=f"airway layer {layer.name}, {layer.altitude_m:g} m"))
    if connectors:
        xy = projection.to_xy(list(connectors.values()))
        ax.scatter(xy[:, 0], xy[:, 1], marker="D", s=16, facecolor="white", edgecolor="#525252",
                   linewidth=0.7, zorder=5, gid="connectors")
        handles.append(Line2D([], [], marker="D", ls="", markersize=4, markerfacecolor="white",
                              markeredgecolor="#525252", label="connector (layer change)"))
    if closed:
        ax.add_collection(LineCollection(list(closed.values()), colors=CLOSED_COLOUR, linewidths=1.4,
                                         linestyles=(0, (1, 1.2)), zorder=3, gid="closed-arcs"))
        handles.append(Line2D([], [], color=CLOSED_COLOUR, lw=1.4, ls=(0, (1, 1.2)), label="closed arc"))
    closed_nodes = {key[1]: (d["lat"], d["lon"]) for key, d in graph.nodes(data=True) if d.get("closed")}
    if closed_nodes:
        xy = projection.to_xy(list(closed_nodes.values()))
        ax.scatter(xy[:, 0], xy[:, 1], marker="x", s=24, color=CLOSED_COLOUR, zorder=4, gid="closed-nodes")
        handles.append(Line2D([], [], color=CLOSED_COLOUR, marker="x", ls="", label="closed node"))
    styles = {}
    for area in no_fly:
        bounded = math.isfinite(area.ceiling_m) or area.floor_m > 0
        style = _RESTRICTED_STYLE if bounded else _NO_FLY_STYLE
        span = (f"{area.floor_m:g}–{area.ceiling_m:g} m" if math.isfinite(area.ceiling_m)
                else f"above {area.floor_m:g} m")
        label = f"no-fly {span} (closes what flies within)" if bounded else "no-fly area"
        styles.setdefault(label, style)
        for polygon in getattr(area.shape, "geoms", [area.shape]):
            ax.add_patch(_polygon_patch(polygon, projection, style, gid="restricted" if bounded else "no-fly"))
    handles += [Patch(**style, alpha=0.6, label=label) for label, style in styles.items()]

    handles += _draw_routes(ax, network, plans, projection, route, scale)
    ax.autoscale_view()
    ax.margins(0.03)
    _add_scale_bar(ax)
    _add_north_arrow(ax)
    if credit:
        ax.text(0.005, 0.005, credit, transform=ax.transAxes, fontsize=6.5, color="#525252", ha="left",
                va="bottom", gid="credit", bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.7, "pad": 1})
    ax.set_xlabel(f"east (m), azimuthal equidistant projection centred at "
                  f"{projection.lat0:.5f}°, {projection.lon0:.5f}°", fontsize=8)
    ax.set_ylabel("north (m)", fontsize=8)
    ax.tick_params(labelsize=7)
    _titles(figure, "Airway map", name)
    figure.legend(handles=handles, loc="outside right upper", fontsize=7.5, frameon=False)
    return figure


def _titles(figure: Figure, title: str, caption: str | None) -> None:
    """A bold title on top and the (wrapped) scenario name as a grey caption at the bottom."""
    figure.suptitle(title, x=0.01, ha="left", fontsize=11, fontweight="bold", gid="title")
    if caption:
        figure.supxlabel(textwrap.fill(caption, 150), x=0.01, ha="left", va="bottom", fontsize=7,
                         color="#525252", gid="caption")


def _draw_routes(ax: Any, network: Any, plans: Sequence[Any], projection: LocalProjection,
                 spec: str, scale: float) -> list[Any]:
    """Chosen routes solid, alternatives dashed, origins and destinations; returns legend handles.

    Drone ids label the origins unless there are more than :data:`MAX_LABELLED_DRONES`.
    """
    colours = _drone_colours(plans)
    labelled = sum(plan.error is None for plan in plans) <= MAX_LABELLED_DRONES
    lowest = min(layer.altitude_m for layer in network.layers)
    origins, destinations, climbed = [], [], False
    for plan in plans:
        shown = shown_routes(plan, spec)
        if shown is None:
            continue
        colour = colours[plan.drone.id]
        for alternative in shown.alternatives:
            xy = projection.to_xy([p[:2] for p in route_geometry(network, alternative.nodes)])
            ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.3 * scale, ls=(0, (4, 2.5)), alpha=0.9, zorder=6,
                    gid=f"alternative:{plan.drone.id}:{alternative.rank}", scalex=False, scaley=False)
        points = route_geometry(network, shown.chosen.nodes)
        xy = projection.to_xy([p[:2] for p in points])
        ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=2.4 * scale, solid_capstyle="round", zorder=7,
                gid=f"route:{plan.drone.id}", scalex=False, scaley=False)  # the streets set the extent
        upper = [xy[i:i + 2] for i in range(len(points) - 1)
                 if min(points[i][2], points[i + 1][2]) > lowest and (xy[i] != xy[i + 1]).any()]
        if upper:
            ax.add_collection(LineCollection(upper, colors="white", linewidths=0.9 * scale,
                                             linestyles=[(0, (1.5, 1.5))], zorder=7.5,
                                             gid=f"upper:{plan.drone.id}"), autolim=False)
            climbed = True
        origins.append(xy[0])
        destinations.append(xy[-1])
        if labelled:
            ax.annotate(str(plan.drone.id), xy[0], xytext=(4, 4), textcoords="offset points", fontsize=6.5,
                        color=colour, fontweight="bold", zorder=9, gid=f"label:{plan.drone.id}",
                        path_effects=[patheffects.withStroke(linewidth=2.2, foreground="white")])
    if not origins:
        return []
    o, d = np.array(origins), np.array(destinations)
    ax.scatter(o[:, 0], o[:, 1], marker="o", s=36 * scale, facecolor="white", edgecolor="black", lw=1.2,
               zorder=8, gid="origins")
    ax.scatter(d[:, 0], d[:, 1], marker="s", s=30 * scale, facecolor="black", edgecolor="white", lw=0.8,
               zorder=8, gid="destinations")
    handles = [
        Line2D([], [], color="#252525", lw=2.4, label=f"chosen route ({spec}), one colour per drone"),
        Line2D([], [], color="#252525", lw=1.3, ls=(0, (4, 2.5)), label="other non-dominated route"),
    ]
    if climbed:
        handles.append(Line2D([], [], color="white", lw=0.9, ls=(0, (1.5, 1.5)),
                              label="chosen route above the lowest airway",
                              path_effects=[patheffects.withStroke(linewidth=3.2, foreground="#252525")]))
    return handles + [
        Line2D([], [], marker="o", ls="", markerfacecolor="white", markeredgecolor="black", label="origin"),
        Line2D([], [], marker="s", ls="", markerfacecolor="black", markeredgecolor="white",
               label="destination"),
    ]


_NO_FLY_STYLE = {"facecolor": NO_FLY_COLOUR, "edgecolor": CLOSED_COLOUR, "hatch": "///"}
_RESTRICTED_STYLE = {"facecolor": "#fee8c8", "edgecolor": "#e6550d", "hatch": "\\\\"}


def _polygon_patch(polygon: Any, projection: LocalProjection, style: Mapping[str, str], gid: str) -> PathPatch:
    """A shapely polygon (lon/lat) as a hatched patch with its holes, in map metres."""
    rings = [polygon.exterior, *polygon.interiors]
    vertices, codes = [], []
    for ring in rings:
        xy = projection.to_xy([(lat, lon) for lon, lat, *_ in ring.coords])
        vertices.extend(xy)
        codes += [MplPath.MOVETO] + [MplPath.LINETO] * (len(xy) - 2) + [MplPath.CLOSEPOLY]
    return PathPatch(MplPath(vertices, codes), **style, alpha=0.6, lw=1.0, zorder=1.5, gid=gid)


def _add_scale_bar(ax: Any) -> None:
    x0, x1 = ax.get_xlim()
    length = _nice_length(x1 - x0)
    label = f"{length / 1000:g} km" if length >= 1000 else f"{length:g} m"
    bar = AnchoredSizeBar(ax.transData, length, label, "lower right", pad=0.6, borderpad=0.8, sep=4,
                          frameon=True, size_vertical=(ax.get_ylim()[1] - ax.get_ylim()[0]) / 250,
                          fontproperties={"size": 8})
    bar.patch.set_alpha(0.8)
    bar.set_gid("scale-bar")
    ax.add_artist(bar)


def _add_north_arrow(ax: Any) -> None:
    ax.annotate("N", xy=(0.96, 0.97), xytext=(0.96, 0.87), xycoords="axes fraction", ha="center",
                va="center", fontsize=10, fontweight="bold", gid="north-arrow",
                arrowprops={"arrowstyle": "-|>", "color": "black", "lw": 1.4})


# --------------------------------------------------------------------------------------------
# the uncertainty picture


def uncertainty_figure(plans: Sequence[Any], *, name: str | None = None) -> Figure:
    """Membership functions of each drone's non-dominated route costs, one axis per drone.

    Only drones with at least two non-dominated routes get an axis; each route's triangle (or
    trapezoid) is labelled with its possibility degree, and the crisp baseline cost is marked.
    """
    several = [plan for plan in plans if plan.error is None and len(plan.pareto) > 1]
    if len(several) > MAX_UNCERTAINTY_DRONES:  # a readable picture: the most uncertain drones
        shown = sorted(several, key=_cost_spread, reverse=True)[:MAX_UNCERTAINTY_DRONES]
        name = f"{name + ': ' if name else ''}the {len(shown)} most uncertain of {len(several)} drones"
        several = [plan for plan in several if plan in shown]
    return _axis_per_drone(several, _draw_memberships, "Uncertainty of the non-dominated route costs", name,
                           "every drone has a single non-dominated route")


def _axis_per_drone(plans: Sequence[Any], draw: Callable[[Any, Any], None], title: str, name: str | None,
                    empty: str) -> Figure:
    """A figure of up to three columns of axes, ``draw(ax, plan)`` on one per plan; ``empty`` if none."""
    columns = min(3, max(len(plans), 1))
    rows = max(math.ceil(len(plans) / columns), 1)
    figure = _new_figure(max(4.6 * columns, 7.0), 4.1 * rows + 0.5)
    _titles(figure, title, name)
    if not plans:
        ax = figure.add_subplot()
        ax.set_axis_off()
        ax.text(0.5, 0.5, empty, ha="center", va="center")
        return figure
    axes = figure.subplots(rows, columns, squeeze=False).ravel()
    for ax, plan in zip(axes, plans):
        draw(ax, plan)
    for ax in axes[len(plans):]:
        ax.set_axis_off()
    return figure


def _cost_spread(plan: Any) -> float:
    """How uncertain a drone's route cost is: from the lowest to the highest bound of its Pareto costs."""
    return max(route.cost.upper for route in plan.pareto) - min(route.cost.lower for route in plan.pareto)


def _draw_memberships(ax: Any, plan: Any) -> None:
    for index, route in enumerate(plan.pareto):
        xs, mu = _fuzzy_vertices(route.cost)
        colour = _rank_colour(route.rank, len(plan.pareto))
        optimal = plan.dijkstra is not None and route.nodes == plan.dijkstra.nodes
        ax.plot(xs, mu, color=colour, lw=1.8, gid=f"triangle:{plan.drone.id}:{route.rank}",
                label=f"#{route.rank}  D={route.possibility:.3f}  GMIR {route.gmir:,.0f} m"
                      + ("  (the Dijkstra route)" if optimal else ""))
        ax.fill(xs, mu, color=colour, alpha=0.12, lw=0)
        ax.annotate(f"D={route.possibility:.2f}", ((xs[1] + xs[2]) / 2, 1.0), xytext=(0, 3 + 8 * index),
                    textcoords="offset points", ha="center", fontsize=7, color=colour,
                    gid=f"possibility:{plan.drone.id}:{route.rank}")
    if plan.crisp is not None:
        ax.axvline(plan.crisp.crisp_cost, color="#de2d26", ls="--", lw=1.2, gid=f"crisp:{plan.drone.id}",
                   label=f"crisp cost {plan.crisp.crisp_cost:,.0f} m")
    ax.set_ylim(0, 1.12 + 0.045 * len(plan.pareto))  # room above the peaks for the stacked D labels
    ax.set_yticks([0, 0.5, 1.0])
    ax.set_title(f"{plan.drone.id}: {plan.drone.origin} → {plan.drone.destination}", fontsize=9,
                 loc="left")
    ax.set_xlabel("route cost (m)", fontsize=8)
    ax.set_ylabel("membership μ", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.25)
    ax.legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(0.0, -0.2), frameon=False)


# --------------------------------------------------------------------------------------------
# energy against the battery


def _flown_routes(plan: Any) -> list[tuple[str, Any]]:
    """``(label, route)`` of each distinct path a drone has with a flight estimate, Dijkstra first."""
    seen, routes = set(), []
    for route in (plan.dijkstra, *plan.pareto, plan.crisp):
        if route is not None and getattr(route, "flight", None) is not None and tuple(route.nodes) not in seen:
            seen.add(tuple(route.nodes))
            routes.append((_route_label(route), route))
    return routes


def energy_figure(plans: Sequence[Any], *, name: str | None = None) -> Figure:
    """The fuzzy energy of each drone's routes against its usable battery, one axis per drone.

    Only drones with at least two distinct routes get an axis (a drone refused for its battery
    too: the picture shows why); each membership function is labelled with Poss and Nec(E ≤ C).
    """
    several = [plan for plan in plans if len(_flown_routes(plan)) > 1]
    return _axis_per_drone(several, _draw_energies, "Energy of the routes against the battery", name,
                           "no drone has two routes with a flight estimate")


def _draw_energies(ax: Any, plan: Any) -> None:
    routes = _flown_routes(plan)
    for index, (label, route) in enumerate(routes):
        flight = route.flight
        xs, mu = _fuzzy_vertices(flight.energy_wh)
        colour = ROUTE_COLOURS[0] if index == 0 else _rank_colour(index, len(routes))
        ax.plot(xs, mu, color=colour, lw=2.0 if index == 0 else 1.3, ls="-" if flight.battery_ok else "--",
                gid=f"energy:{plan.drone.id}:{label}",
                label=f"{label}: Poss {flight.possibility:.2f}, Nec {flight.necessity:.2f}"
                      + ("" if flight.battery_ok else " (short)"))
        ax.fill(xs, mu, color=colour, alpha=0.10, lw=0)
    capacity = routes[0][1].flight.capacity_wh
    ax.axvline(capacity, color="#de2d26", lw=1.6, gid=f"capacity:{plan.drone.id}",
               label=f"usable battery C = {capacity:,.1f} Wh")
    ax.set_ylim(0, 1.1)
    ax.set_yticks([0, 0.5, 1.0])
    ax.set_title(f"{plan.drone.id}: {plan.drone.origin} → {plan.drone.destination} ({plan.drone.aircraft})",
                 fontsize=9, loc="left")
    ax.set_xlabel("energy (Wh)", fontsize=8)
    ax.set_ylabel("membership μ", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.25)
    ax.legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(0.0, -0.2), frameon=False)


# --------------------------------------------------------------------------------------------
# altitude profiles


def altitude_profile(network: Any, plan: Any, *, route: str = "dijkstra",
                     missions: Mapping[str, Any] | None = None, name: str | None = None,
                     colour: str = ROUTE_COLOURS[0], aircraft: Any = None,
                     winds: Mapping[str, Any] | None = None, flight: FlightSettings = FlightSettings()) -> Figure:
    """Distance flown against altitude for a drone's chosen route and its alternatives.

    ``missions`` maps a route label (``"dijkstra"``, ``"pareto:2"``, ``"crisp"``) to the mission
    built from it; a route with a mission is drawn from its items (take-off, street shape points,
    vertical layer changes, landing), one without from the route itself. Take-off and landing
    start from and end on the ground, and a ground line runs under the chosen route (the ground
    under each node it passes, :func:`ground_under`): 0 when altitudes are above take-off, the
    ground elevation when the network is AMSL (the axis says which). With the drone's
    ``aircraft`` (and the layer ``winds``) a second panel draws the chosen route's altitude against
    time from :func:`planner.flight.model.leg_times`, timed as the scenario's ``flight`` settings say.
    """
    shown = shown_routes(plan, route)
    timed = shown is not None and aircraft is not None
    figure = _new_figure(8.0, 6.6 if timed else 4.0)
    ax, time_ax = figure.subplots(2, 1) if timed else (figure.add_subplot(), None)
    _titles(figure, f"Altitude profile: {plan.drone.id}", name)
    if shown is None:
        ax.set_axis_off()
        why = plan.error or f"it has {len(plan.pareto)} Pareto route{'s' if len(plan.pareto) != 1 else ''}"
        ax.text(0.5, 0.5, f"no route {route!r}: {why}", ha="center", va="center", wrap=True)
        return figure
    missions = missions or {}
    amsl = getattr(network, "altitude_reference", "home") == "amsl"
    way_back = getattr(plan, "back", None)              # a mission that comes home flies it too
    back = tuple(way_back.nodes) if way_back is not None else ()
    changes, grounds = [], []
    for r, solid in [(shown.chosen, True), *[(a, False) for a in shown.alternatives]]:
        label = shown.chosen_label if solid else _route_label(r)
        points = (mission_flight(missions[label]) if label in missions
                  else _ground_to_ground(route_geometry(network, r.nodes), network.ground(r.nodes[0]),
                                         network.ground(r.nodes[-1])))
        distance, altitude = distance_along(points), np.array([p[2] for p in points])
        line_colour = colour if solid else _rank_colour(r.rank, len(plan.pareto))
        ax.plot(distance, altitude, color=line_colour,
                lw=2.2 if solid else 1.2, ls="-" if solid else (0, (4, 2.5)), zorder=3 if solid else 2,
                gid=f"profile:{plan.drone.id}:{label}",
                label=f"{label}{' (mission)' if label in missions else ''}: {distance[-1]:,.0f} m")
        ground = ground_under(network, (*r.nodes, *back), points, distance)
        grounds.append((solid, label, distance, ground, line_colour))
        at = _layer_changes(altitude)
        if at:
            changes.append((label, distance[at], altitude[at]))
    for index, (label, distance, altitude) in enumerate(changes):
        ax.scatter(distance, altitude, marker="^", s=24, color="black", zorder=4, gid=f"layer-changes:{label}",
                   label=None if index else "layer change")
    for index, layer in enumerate(network.layers):
        ax.axhline(layer.altitude_m, color=LAYER_COLOURS[index % len(LAYER_COLOURS)], lw=4, zorder=1,
                   alpha=0.8, gid=f"layer:{layer.name}")
        ax.annotate(f"{layer.name} {layer.altitude_m:g} m", (1.0, layer.altitude_m), xycoords=("axes fraction",
                    "data"), xytext=(4, 0), textcoords="offset points", va="center", fontsize=7)
    low = float(min(np.min(ground) for *_, ground, _ in grounds))
    top = max(layer.altitude_m for layer in network.layers)
    span = max(top - low, 1.0)
    bottom = low - 0.06 * span
    alternative_ground = False
    for solid, label, distance, ground, line_colour in grounds:    # the chosen route's filled, the others' dotted
        if solid:
            ax.fill_between(distance, ground, bottom, color=GROUND_FILL, lw=0, zorder=0.5,
                            gid=f"ground-fill:{plan.drone.id}")
            ax.plot(distance, ground, color=GROUND_COLOUR, lw=1.3, zorder=2.5, gid=f"ground:{plan.drone.id}",
                    label="ground under the route (elevation AMSL)" if amsl
                    else "ground: 0 m, altitudes are above take-off")
        elif amsl:                                      # above take-off every route's ground is the same 0
            ax.plot(distance, ground, color=line_colour, lw=0.8, ls=(0, (1, 1.5)), zorder=2.4,
                    gid=f"ground-alternative:{plan.drone.id}:{label}",
                    label=None if alternative_ground else "ground under another route (its colour)")
            alternative_ground = True
    ax.set_ylim(bottom, top + 0.15 * span + 1)
    ax.margins(x=0.015)
    ax.set_xlabel("distance along the route (m)")
    altitude_label = "altitude AMSL (m)" if amsl else "altitude above take-off (m)"
    ax.set_ylabel(altitude_label)
    ax.grid(alpha=0.25)
    if time_ax is not None:
        _time_profile(time_ax, network, plan, shown.chosen, aircraft, winds, colour, flight)
        time_ax.set_ylim(ax.get_ylim())
        time_ax.set_ylabel(altitude_label)
    figure.legend(loc="outside right upper", fontsize=7, frameon=False)
    return figure


def _time_profile(ax: Any, network: Any, plan: Any, route: Any, aircraft: Any, winds: Any, colour: str,
                  flight: FlightSettings) -> None:
    """Altitude against the fuzzy time of each leg end: most possible, and the earliest and latest."""
    times = leg_times(network, route, aircraft, winds=winds, times=mission_times(network, aircraft, flight))
    altitude = [times[0].leg.altitude_from_m] + [t.leg.altitude_to_m for t in times]
    ends = [times[0].entry] + [t.exit for t in times]
    for corner, style, gid, label in ((1, "-", "time-profile", "most possible time"),
                                      (0, ":", "time-earliest", "earliest and latest"),
                                      (3, ":", "time-latest", None)):
        minutes = [end.corners[corner] / 60 for end in ends]
        ax.plot(minutes, altitude, color=colour, lw=2.0 if corner == 1 else 1.0, ls=style,
                gid=f"{gid}:{plan.drone.id}", label=label)
    last = ends[-1].corners
    ax.set_xlabel(f"time from take-off (min), {aircraft.name}; touchdown at {last[1] / 60:.1f} min "
                  f"({last[0] / 60:.1f} to {last[3] / 60:.1f})", fontsize=8)
    ax.margins(x=0.015)
    ax.grid(alpha=0.25)


def _layer_changes(altitude: np.ndarray) -> list[int]:
    """Indices where a flight in the air starts a vertical move to another altitude.

    The first move (the take-off's climb from the ground) and the last (the landing's descent to
    it) are no layer changes, wherever the ground is (0 above take-off, its elevation AMSL).
    """
    return [i for i in range(1, len(altitude) - 2) if altitude[i] != altitude[i + 1]]


def _ground_to_ground(points: list[tuple[float, float, float]], start_ground: float = 0.0,
                      end_ground: float = 0.0) -> list[tuple[float, float, float]]:
    """A route's airway polyline with the vertical take-off from ``start_ground`` before it and the
    landing to ``end_ground`` after it (the ground at the origin and the destination)."""
    (lat0, lon0, _), (lat1, lon1, _) = points[0], points[-1]
    return [(lat0, lon0, float(start_ground)), *points, (lat1, lon1, float(end_ground))]


# --------------------------------------------------------------------------------------------
# files


def safe_file_name(text: Any) -> str:
    """``text`` with every character outside ``A-Za-z0-9._-`` replaced by ``_`` (drone ids in file names)."""
    return re.sub(r"[^A-Za-z0-9._-]", "_", str(text)) or "_"


def save_figure(figure: Figure, path: str | os.PathLike[str]) -> Path:
    """Write ``figure`` as PNG to ``path`` atomically (a reader never sees half a file)."""
    path = Path(path)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_atomically(path, buffer.getvalue())


def render_all(plans: Sequence[Any], network: Any, out_dir: str | os.PathLike[str], *,
               no_fly: Iterable[Any] = (), route: str = "dijkstra",
               missions: Mapping[Any, Mapping[str, Any]] | None = None, name: str | None = None,
               credit: str | None = None,
               progress: Callable[[int, int, Path], None] | None = None,
               aircraft: Mapping[Any, Any] | None = None, winds: Mapping[str, Any] | None = None,
               flight: FlightSettings = FlightSettings()) -> list[Path]:
    """Write ``airways.png``, ``uncertainty.png``, ``energy.png`` and ``profile-<drone>.png`` into ``out_dir``.

    ``missions`` maps a drone id to its route-label → mission mapping (see :func:`altitude_profile`),
    ``aircraft`` a drone id to its aircraft type (the profiles then gain their time panel);
    ``progress(done, total, path)`` is called after each file. Returns the paths written.
    """
    out = Path(out_dir)
    missions = missions or {}
    colours = _drone_colours(plans)
    jobs: list[tuple[str, Callable[[], Figure]]] = [
        ("airways.png", lambda: airway_map(network, plans, no_fly=no_fly, route=route, name=name, credit=credit)),
        ("uncertainty.png", lambda: uncertainty_figure(plans, name=name)),
        ("energy.png", lambda: energy_figure(plans, name=name)),
    ]
    jobs += [(f"profile-{safe_file_name(plan.drone.id)}.png",
              lambda plan=plan: altitude_profile(network, plan, route=route, name=name,
                                                 missions=missions.get(plan.drone.id),
                                                 colour=colours[plan.drone.id],
                                                 aircraft=(aircraft or {}).get(plan.drone.id), winds=winds,
                                                 flight=flight))
             for plan in plans if plan.error is None]
    written = []
    for filename, build in jobs:
        written.append(save_figure(build(), out / filename))
        if progress is not None:
            progress(len(written), len(jobs), written[-1])
    return written


def data_credit(scenario: Any) -> str | None:
    """The attribution the map must show for a bundled scenario (all are OpenStreetMap extracts)."""
    bundled = {scenario_path(name).resolve() for name in scenario_names()}
    return OSM_CREDIT if Path(scenario.source).resolve() in bundled else None


def route_missions(scenario: Scenario, plans: Sequence[Any], spec: str = "dijkstra",
                   flavours: Mapping[Any, Flavour] | None = None) -> dict[Any, dict[str, Any]]:
    """Each drone's missions for its chosen and alternative routes, for the altitude profiles.

    ``flavours`` overrides a drone's scenario flavour by drone id.
    """
    missions: dict[Any, dict[str, Any]] = {}
    for plan in plans:
        shown = shown_routes(plan, spec)
        if shown is None:
            continue
        flavour = (flavours or {}).get(plan.drone.id, scenario.vehicle(plan.drone).flavour)
        routes = {shown.chosen_label: shown.chosen, **{_route_label(r): r for r in shown.alternatives}}
        missions[plan.drone.id] = {label: mission_builder(scenario, plan.drone, r, back=plan.back)(flavour)
                                   for label, r in routes.items()}
    return missions
