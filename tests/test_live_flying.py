"""The live map of a flying fleet (issue 25), end to end without a browser: the watched simulated fleet of
tests/_watched.py flies with its map served, and a reader of the map's server-sent events sees its
snapshots in time order, stamped with UTC and mode names, the last one showing every drone ended."""

from __future__ import annotations

import threading
from contextlib import contextmanager

import pytest
from pymavlink import mavutil

from _live import Stream
from _watched import fly_watched
from zsp.live import serve_fleet
from zsp.live.server import KEEPALIVE_S


def test_the_map_of_a_flying_fleet_ends_showing_every_drone_ended():
    events: list = []

    @contextmanager
    def served(scenario, fleet):
        live = serve_fleet(scenario, fleet)
        stream = Stream(live.port, read_s=2 * KEEPALIVE_S)            # a keep-alive at least every KEEPALIVE_S

        def read() -> None:
            while (event := stream.next()) is not None:
                events.append(event)

        reader = threading.Thread(target=read, name="sse-reader")
        reader.start()
        try:
            yield live
        finally:
            live.close()                                              # ends the stream: the reader returns
            reader.join(timeout=10)
            stream.close()
        assert not reader.is_alive()

    flown = fly_watched({}, on_fleet=served)
    assert events[0] == ("trails", {})
    snapshots = [data for event, data in events if event == "snapshot"]
    assert len(snapshots) > 100                                        # a flight of minutes, a snapshot a second
    assert [s["t"] for s in snapshots] == sorted(s["t"] for s in snapshots)
    offset = snapshots[0]["utc"] - snapshots[0]["t"]
    assert all(s["utc"] == pytest.approx(s["t"] + offset) for s in snapshots)
    last = snapshots[-1]
    assert last["done"] and {v["drone"]: v["state"] for v in last["vehicles"]} == {"a": "ended", "b": "ended"}
    assert not any(s["done"] for s in snapshots[:-1])
    assert [d["state"] for d in flown.report["drones"]] == ["ended", "ended"]
    # the mode names are pymavlink's for the HEARTBEAT custom_mode each vehicle sent
    named = {(v["mode"], v["mode_name"]) for s in snapshots for v in s["vehicles"] if v["mode"] is not None}
    assert named and all(name == mavutil.mode_mapping_acm[mode] for mode, name in named)
    assert "AUTO" in {name for _, name in named}
    # each drone shows as ended in the snapshot published when its watch ended, not a second later
    for drone in ("a", "b"):
        (ended_at,) = [t["t_utc"] for t in flown.drone(drone)["transitions"] if t["to"] == "ended"]
        first = next(s for s in snapshots if any(v["drone"] == drone and v["state"] == "ended" for v in s["vehicles"]))
        assert first["utc"] - ended_at < 0.5
