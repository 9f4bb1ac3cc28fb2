"""A small deconflicted fleet's 4-D plans, placed but not flown, for the live map's tests.

:func:`planned_fleet` plans the two drones of the watched fleet's grid scenario (tests/_watched.py),
builds each one's ArduPilot mission and turns its placement into the :class:`~missions.plan4d.PlannedFlight`
the monitor watches (what :func:`zsp.flying.watch_flights` does once a drone has started);
:func:`planned_map` serves them on a :class:`~zsp.live.LiveMap`; :class:`Stream` reads its ``/events``.
"""

from __future__ import annotations

import http.client
import json
from datetime import datetime, timezone
from functools import lru_cache

from _watched import DRONES, scenario_document
from missions.items import Flavour
from missions.plan4d import planned_flight
from zsp.deconfliction import deconflict_scenario, departure_times, planned_holds
from zsp.jobs import mission_builder
from zsp.live import LiveMap
from zsp.live.layers import airspace_layer, reservations_layer
from zsp.live.server import HOST
from zsp.scenario import load_scenario

#: s: the longest any one read of a stream may wait.
READ_S = 5.0
#: The plan's time 0.
START = datetime(2026, 12, 16, 17, 0, tzinfo=timezone.utc)


@lru_cache(maxsize=1)
def planned_fleet(flavour: Flavour = Flavour.ARDUPILOT):
    """``(scenario, {drone: PlannedFlight})`` of the grid scenario's two drones (module docstring), each of
    ``flavour``: planned as that autopilot flies, on its mission."""
    scenario = load_scenario(scenario_document(drones=[{**d, "flavour": flavour.value} for d in DRONES]))
    result, _ = deconflict_scenario(scenario)
    placements = {p.request.id: p for p in result.placed}
    departures, _ = departure_times(result, START, {d.id: flavour for d in scenario.drones})
    holds, settings = planned_holds(result), scenario.deconfliction.settings
    plans = {}
    for drone in scenario.drones:
        mission = mission_builder(scenario, drone, placements[drone.id].chosen.route, departure=departures[drone.id],
                                  holds_s=holds.get(drone.id))(flavour)
        plans[drone.id] = planned_flight(placements[drone.id], START, mission,
                                         horizontal_m=settings.separation.horizontal_m,
                                         vertical_m=settings.separation.vertical_m,
                                         level=settings.conflict_possibility,
                                         battery_wh=scenario.aircraft_of(drone).battery_wh)
    return scenario, plans


def planned_map() -> LiveMap:
    """A live map of :func:`planned_fleet`: its airspace (named ``grid``) and both drones' reservations."""
    scenario, plans = planned_fleet()
    return LiveMap({**airspace_layer(scenario.network), "name": "grid"}, lambda: reservations_layer(plans.values()))


class Stream:
    """A reader of ``/events``: :meth:`next` is the next ``(event, data)``."""

    def __init__(self, port: int, *, read_s: float = READ_S) -> None:
        self.connection = http.client.HTTPConnection(HOST, port, timeout=read_s)
        self.connection.request("GET", "/events")
        self.response = self.connection.getresponse()
        assert self.response.status == 200
        assert self.response.getheader("Content-Type") == "text/event-stream"

    def next(self) -> tuple[str, object] | None:
        """The next event (comments and the ``retry`` field skipped); None when the stream has ended."""
        event, data = "message", []
        while True:
            line = self.response.fp.readline()
            if not line:
                return None
            line = line.decode().rstrip("\n")
            if line == "" and data:
                return event, json.loads("\n".join(data))
            if line.startswith("event: "):
                event = line[7:]
            elif line.startswith("data: "):
                data.append(line[6:])

    def close(self) -> None:
        self.connection.close()
