"""The live map's server over real loopback sockets (issue 25): its page and layers, the snapshots' stream
in order, 127.0.0.1 only, and a port free again once it is closed.

The layers are checked against what the grid scenario is made of (tests/_deconflict_fixtures.grid_data:
nodes 0.004° apart) and against the plans' own numbers, measured here with pyproj's geodesics."""

from __future__ import annotations

import http.client
import json
import socket
import threading
import time

import pytest
from pyproj import Geod
from shapely.geometry import LineString, Polygon

from _live import READ_S, START, Stream, planned_fleet, planned_map
from gateway.messages import Address, GlobalPositionInt, Heartbeat
from gateway.response import Policy
from gateway.watch import FleetWatch, Watch
from missions.items import Flavour
from pymavlink.dialects.v20 import common as mavlink
from zsp.errors import AppInputError
from zsp.live import LiveMap, serve_fleet
from zsp.live.layers import reservations_layer
from zsp.live.server import HOST

GEOD = Geod(ellps="WGS84")


@pytest.fixture(scope="module")
def fleet_plans():
    return planned_fleet()


@pytest.fixture
def live():
    with planned_map() as live:
        yield live


def get(port: int, path: str, host: str | None = None) -> tuple[int, dict, bytes]:
    connection = http.client.HTTPConnection(HOST, port, timeout=READ_S)
    headers = {} if host is None else {"Host": host}
    connection.request("GET", path, headers=headers)
    response = connection.getresponse()
    body = response.read()
    connection.close()
    return response.status, dict(response.getheaders()), body


def snapshot(t: float, *positions) -> dict:
    """A snapshot as FleetWatch.snapshot makes it, one vehicle per ``(drone, lat, lon)`` (None: no position)."""
    vehicles = []
    for k, (drone, lat, lon) in enumerate(positions):
        vehicles.append({"drone": drone, "system_id": k + 1, "state": "conforming", "leg": 1, "lateness_s": 0.5,
                         "battery_pct": 90, "mode": 3, "armed": True, "excursion": None, "response": None,
                         "position": None if lat is None else {"lat": lat, "lon": lon, "alt_m": 60.0,
                                                               "ground_speed_m_s": 8.0, "age_s": 0.1}})
    return {"t": t, "vehicles": vehicles}


def test_the_page_and_its_files_are_served(live):
    status, headers, body = get(live.port, "/")
    assert status == 200 and headers["Content-Type"].startswith("text/html")
    page = body.decode()
    for script in ('src="/static/leaflet/leaflet.js"', 'src="/static/live.js"', 'href="/static/leaflet/leaflet.css"'):
        assert script in page
    assert "http" not in page.replace("http-equiv", "")         # nothing from the internet
    status, headers, body = get(live.port, "/static/leaflet/leaflet.js")
    assert status == 200 and headers["Content-Type"].startswith("text/javascript")
    assert b"Leaflet 1.9.4" in body[:200]
    status, _, body = get(live.port, "/static/leaflet/LICENSE")
    assert status == 200 and body.startswith(b"BSD 2-Clause License")
    assert headers["Content-Security-Policy"].startswith("default-src 'self'")
    for missing in ("/nothing", "/static/../server.py", "/static/live.py", "/static/index.html"):
        assert get(live.port, missing)[0] == 404, missing


def test_the_airspace_is_the_grid_of_streets(live):
    status, headers, body = get(live.port, "/airspace.geojson")
    assert status == 200 and headers["Content-Type"] == "application/geo+json"
    layer = json.loads(body)
    assert layer["name"] == "grid" and layer["type"] == "FeatureCollection"
    airways = [f for f in layer["features"] if f["properties"]["feature"] == "airway"]
    nodes = {(round(-102.29 + c * 0.004, 6), round(21.88 + r * 0.004, 6)) for r in range(3) for c in range(3)}
    ends = set()
    for airway in airways:
        (lon0, lat0), *_, (lon1, lat1) = airway["geometry"]["coordinates"]
        ends.add(frozenset({(round(lon0, 6), round(lat0, 6)), (round(lon1, 6), round(lat1, 6))}))
        assert airway["properties"]["layer"] == "low" and airway["properties"]["altitude_m"] == 60.0
    # a 3 x 3 grid has 12 streets, each drawn once (both directions are one line), between two neighbours
    assert len(airways) == 12 == len(ends)
    assert all(len(pair) == 2 and pair <= nodes for pair in ends)


def test_each_reservation_is_its_plans_volumes(live, fleet_plans):
    _, plans = fleet_plans
    layer = json.loads(get(live.port, "/reservations.geojson")[2])
    for drone, plan in plans.items():
        shapes = [f for f in layer["features"] if f["properties"]["drone"] == drone]
        assert [(f["properties"]["leg"], f["properties"]["start_utc"], f["properties"]["end_utc"]) for f in shapes] == \
            [(v.leg, v.start_s, v.end_s) for v in plan.volumes]
        for shape, volume in zip(shapes, plan.volumes):
            ring = shape["geometry"]["coordinates"][0]
            area, _ = GEOD.geometry_area_perimeter(Polygon(ring))
            assert area > 0                                       # counter-clockwise, as RFC 7946 asks
            r = volume.radius_m                                   # a stadium: the track's length by 2 r, two half discs
            length = LineString(volume.xy).length if len(volume.xy) > 1 else 0.0
            assert area == pytest.approx(2 * r * length + 3.1416 * r * r, rel=0.01)


def test_the_stream_delivers_each_snapshot_in_order_and_a_late_page_its_trails(live):
    first = Stream(live.port)
    assert first.next() == ("trails", {})
    sent = [snapshot(100.0 + k, ("a", 21.88, -102.29 + 0.0005 * k), ("b", None, None)) for k in range(5)]
    for s in sent:
        live.publish(s)
    assert [first.next() for _ in sent] == [("snapshot", s) for s in sent]
    late = Stream(live.port)
    assert late.next() == ("trails", {"a": [[21.88, -102.29 + 0.0005 * k] for k in range(5)], "b": []})
    assert late.next() == ("snapshot", sent[-1])
    again = snapshot(105.0, ("a", 21.88, -102.29 + 0.002), ("b", 21.888, -102.29))
    live.publish(again)
    assert first.next() == late.next() == ("snapshot", again)
    first.close()
    late.close()


def test_it_listens_on_127_0_0_1_only_and_answers_only_its_own_host(live):
    assert live._server.server_address[0] == HOST and live.url == f"http://127.0.0.1:{live.port}/"
    with pytest.raises(ConnectionRefusedError):                  # another loopback address: nobody listens there
        socket.create_connection(("127.0.0.2", live.port), timeout=READ_S)
    assert get(live.port, "/", host=f"localhost:{live.port}")[0] == 200
    for host in (f"example.org:{live.port}", "127.0.0.1", f"127.0.0.1:{live.port + 1}"):
        status, _, body = get(live.port, "/airspace.geojson", host=host)
        assert status == 403 and b"own address" in body, host


def test_close_ends_the_streams_and_frees_the_port():
    before = set(threading.enumerate())
    live = LiveMap({"type": "FeatureCollection", "features": []}, lambda: {"type": "FeatureCollection", "features": []})
    port, stream = live.port, Stream(live.port)
    assert stream.next() == ("trails", {})
    idle = socket.create_connection((HOST, port), timeout=READ_S)   # a connection that never sends its request
    deadline = time.monotonic() + READ_S                           # accepted: its request thread has started
    while len(set(threading.enumerate()) - before) < 3 and time.monotonic() < deadline:   # server, stream, idle
        time.sleep(0.01)
    assert len(set(threading.enumerate()) - before) == 3
    live.close()
    assert stream.next() is None                                   # the stream ended
    assert idle.recv(1) == b""                                     # the idle connection was shut
    assert set(threading.enumerate()) == before                    # its server and request threads were joined
    with socket.create_server((HOST, port)):                       # the port is free again
        pass
    with LiveMap({"type": "FeatureCollection", "features": []}, dict, port=port) as again:
        assert again.port == port
        with pytest.raises(AppInputError, match=rf"--web {port}: cannot listen on 127.0.0.1:{port}"):
            LiveMap({}, dict, port=port)
    for wrong in (-1, 65536, 80.0):
        with pytest.raises(AppInputError, match=r"a TCP port is 0 \(a free one\) to 65535"):
            LiveMap({}, dict, port=wrong)
    stream.close()
    idle.close()


def test_serve_fleet_shows_a_watched_drone_with_its_utc_mode_and_reservation(fleet_plans):
    scenario, plans = fleet_plans
    fleet, offset = FleetWatch(), START.timestamp() - 60.0 - 1000.0     # the driver's 1000 s: a minute before the plan
    watch = Watch(plans["a"], Address(1, 1), Flavour.ARDUPILOT, Policy.ALERT, utc_offset_s=offset, fleet=fleet)
    with serve_fleet(scenario, fleet) as live:
        stream = Stream(live.port)
        assert stream.next() == ("trails", {})
        assert json.loads(get(live.port, "/reservations.geojson")[2])["features"] == []     # no snapshot yet
        vehicle = Address(1, 1)
        watch.start(1000.0)                                        # the fleet's first second: no position yet
        event, shown = stream.next()
        assert event == "snapshot" and shown["vehicles"][0]["position"] is None
        assert shown["vehicles"][0]["state"] == "planned" and shown["vehicles"][0]["mode_name"] is None
        armed = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        watch.receive(vehicle, Heartbeat(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                         base_mode=armed, custom_mode=3), 1000.2)     # within that second: not sent
        watch.receive(vehicle, GlobalPositionInt(1000, 218800000, -1022900000, 1_900_000, 60_000), 1001.5)
        event, shown = stream.next()
        assert event == "snapshot" and shown["utc"] == pytest.approx(shown["t"] + offset)
        (a,) = shown["vehicles"]
        assert (a["drone"], a["mode"], a["mode_name"], a["armed"]) == ("a", 3, "AUTO", True)
        assert a["position"]["lat"] == 21.88 and a["position"]["alt_m"] == 60.0
        served = json.loads(get(live.port, "/reservations.geojson")[2])
        assert served == json.loads(json.dumps(reservations_layer([plans["a"]])))
        stream.close()
