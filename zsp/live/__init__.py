"""The live map of ``zsp fly --web PORT``: a page on 127.0.0.1 that shows the fleet as it flies.

* :mod:`zsp.live.layers`: what the map draws that does not move, as GeoJSON: the scenario's airways
  per layer, its connectors and no-fly volumes, and each watched drone's reservation (the volumes
  of its 4-D plan, :mod:`missions.plan4d`).
* :mod:`zsp.live.server`: :class:`LiveMap`, an HTTP server on the loopback interface only that serves
  the page, those layers and a server-sent-events stream of the fleet's snapshots
  (:meth:`gateway.watch.FleetWatch.snapshot`), with every drone's trail for a page opened late.
* :mod:`zsp.live.fleet`: :func:`serve_fleet`, the map of a :class:`gateway.watch.FleetWatch`, fed
  as the fleet's watch publishes its snapshots (once a second, and when a drone's watch ends).
* ``static/``: the page (HTML, JavaScript, CSS) and Leaflet, the map library, shipped with the
  package (its licence beside it): no tiles, no internet, vector layers only.
"""

from zsp.live.fleet import serve_fleet
from zsp.live.server import LiveMap

__all__ = ["LiveMap", "serve_fleet"]
