"""The live map of a watched fleet: :func:`serve_fleet`, what ``zsp fly --web PORT`` opens.

It draws the scenario's airspace, each watched drone's reservation (the volumes of its 4-D plan, added
when its watch first shows in a snapshot) and the fleet's snapshots as its watch publishes them
(:meth:`gateway.watch.FleetWatch.subscribe`: once a second, and when a drone's watch ends).
"""

from __future__ import annotations

from gateway.watch import FleetWatch
from zsp.live.layers import airspace_layer, reservations_layer
from zsp.live.server import LiveMap

__all__ = ["serve_fleet"]


def serve_fleet(scenario, fleet: FleetWatch, *, port: int = 0) -> LiveMap:
    """Open the live map of ``fleet`` flying ``scenario`` (a :class:`zsp.scenario.Scenario`) on ``port``
    of 127.0.0.1 (0: a free one); the caller closes it (:meth:`LiveMap.close`)."""
    airspace = {**airspace_layer(scenario.network, scenario.no_fly), "name": scenario.name}
    reserved = {"drones": (), "layer": reservations_layer(())}   # replaced whole, read by the server's threads

    def publish(snapshot: dict) -> None:
        drones = tuple(v["drone"] for v in snapshot["vehicles"])
        if drones != reserved["drones"]:
            reserved.update(drones=drones, layer=reservations_layer(fleet.watches[d].plan for d in drones))
        live.publish(snapshot)

    live = LiveMap(airspace, lambda: reserved["layer"], port=port)
    fleet.subscribe(publish)
    return live
