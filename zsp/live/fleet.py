"""The live map of a watched fleet: :func:`serve_fleet`, what ``zsp fly --web PORT`` opens.

It draws the scenario's airspace, each watched drone's reservation (the volumes of its 4-D plan, added
when its watch first shows in a snapshot) and, once a second of the fleet's watch
(:meth:`gateway.watch.FleetWatch.subscribe`), its snapshot, stamped for the page: ``utc`` (the
driver's clock plus the fleet's UTC offset) and per vehicle ``mode_name``, its HEARTBEAT's
``custom_mode`` named as its autopilot names it (pymavlink's tables of ArduCopter's and PX4's modes).
"""

from __future__ import annotations

from pymavlink import mavutil

from gateway.watch import FleetWatch
from missions.items import Flavour
from zsp.live.layers import airspace_layer, reservations_layer
from zsp.live.server import LiveMap

__all__ = ["serve_fleet", "mode_name"]


def serve_fleet(scenario, fleet: FleetWatch, *, port: int = 0) -> LiveMap:
    """Open the live map of ``fleet`` flying ``scenario`` (a :class:`zsp.scenario.Scenario`) on ``port``
    of 127.0.0.1 (0: a free one); the caller closes it (:meth:`LiveMap.close`)."""
    airspace = {**airspace_layer(scenario.network, scenario.no_fly), "name": scenario.name}
    reserved = {"drones": (), "layer": reservations_layer(())}   # replaced whole, read by the server's threads

    def publish(snapshot: dict) -> None:
        watches = fleet.watches
        drones = tuple(v["drone"] for v in snapshot["vehicles"])
        if drones != reserved["drones"]:
            reserved.update(drones=drones, layer=reservations_layer(watches[d].plan for d in drones))
        offset = next(iter(watches.values())).offset if watches else None
        live.publish({**snapshot, "utc": None if offset is None else snapshot["t"] + offset,
                      "vehicles": [{**v, "mode_name": mode_name(watches[v["drone"]].flavour, v["mode"])}
                                   for v in snapshot["vehicles"]]})

    live = LiveMap(airspace, lambda: reserved["layer"], port=port)
    fleet.subscribe(publish)
    return live


def mode_name(flavour: Flavour, custom_mode: int | None) -> str | None:
    """A HEARTBEAT's ``custom_mode`` by name (None when unknown): ArduCopter's numbers, PX4's main and sub modes."""
    if custom_mode is None:
        return None
    if flavour is Flavour.ARDUPILOT:
        return mavutil.mode_mapping_acm.get(custom_mode, str(custom_mode))
    return mavutil.interpret_px4_mode(mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode)
