"""The simulated ArduCopter flies the missions the real one flew, and reaches every item when it did (issue 22).

The 35 calibration flights of the real ArduCopter V4.7.0-dev SITL (docs/calibration/: all 15 drones of
simulation-2 and the first 20 of city) are flown again on ``sitl_stubs`` over loopback UDP, all at
once, behind one peer at a speed-up. Each flight's mission is rebuilt from the inputs
``scripts/model_vs_sitl.py`` recorded for it (model-vs-sitl.json: the flown item positions in local
metres from home, each DO_CHANGE_SPEED's speed, how long the vehicle was armed before
MISSION_START) and the flown item list; the positions become latitudes and longitudes through
``planner.airspace.geo.LocalProjection`` (pyproj), not through the stub's own flat-earth arithmetic.

Each vehicle is uploaded, asked for GLOBAL_POSITION_INT, EXTENDED_SYS_STATE and MISSION_CURRENT (an
ArduCopter sends none unasked), armed, started as long after arming as the real one was, and timed
as scripts/fly_sitl.py timed the real one: on the vehicle's clock (``time_boot_ms`` of the newest
GLOBAL_POSITION_INT before the event) from MISSION_START accepted, an item at its
MISSION_ITEM_REACHED, the NAV_TAKEOFF (whose report the DO_CHANGE_SPEED done in the same instant
overwrites, on the real vehicle too) when the next item is reached or MISSION_CURRENT steps past it,
the NAV_LAND when EXTENDED_SYS_STATE says on the ground. Every item must be reached within 5 % of its
elapsed time on the real vehicle, and no NAV_TAKEOFF or NAV_LAND reported, as the real one did not.
"""

from __future__ import annotations

import json
import socket
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import pytest

from gateway.dialect import mavlink, new_mav
from gateway.messages import (CommandAck, CommandLong, ExtendedSysState, GlobalPositionInt, Heartbeat, MissionAck,
                              MissionCount, MissionCurrent, MissionItemInt, MissionItemReached, MissionRequest,
                              MissionRequestInt, decode, encode)
from missions.items import Command, Frame, Home, MissionItem, home_item
from planner.airspace.geo import LocalProjection
from sitl_stubs.peer import HOST, Peer

CALIBRATION = Path(__file__).resolve().parent.parent / "docs" / "calibration"
#: The real vehicles' reach times, as the stub must meet them: a share of the elapsed time.
WITHIN = 0.05
SPEEDUP = 20.0
#: Hz of the vehicle's clock: positions (the clock the events are timed on), landed state, mission item.
RATES = {mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 2.0, mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
         mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0}
#: Where every simulated flight starts (any place: the flights are in metres from home).
HOME = Home(21.8758652, -102.2748765, 1880.0)
COMMANDS = {"NAV_TAKEOFF": Command.NAV_TAKEOFF, "NAV_WAYPOINT": Command.NAV_WAYPOINT, "NAV_LAND": Command.NAV_LAND}


def _flights() -> list[dict]:
    return json.loads((CALIBRATION / "model-vs-sitl.json").read_text())["flights"]


def mission_items(flight: dict) -> list[MissionItem]:
    """The flight's mission as uploaded: home, then each flown item at its recorded point."""
    path = flight["path"]
    projection = LocalProjection(HOME.lat, HOME.lon)
    items = [replace(home_item(HOME), current=1)]
    for seq, (item, point) in enumerate(zip(flight["per_item"], path["point_of_item"]), start=1):
        if item["command"] == "DO_CHANGE_SPEED":                     # ground speed, the next leg's
            items.append(MissionItem(seq=seq, frame=Frame.MISSION, command=Command.DO_CHANGE_SPEED, param1=1.0,
                                     param2=path["speeds_m_s"][point], param3=-1.0))
            continue
        x, y, z = path["points"][point]
        lat, lon = projection.to_latlon([(x, y)])[0]
        items.append(MissionItem(seq=seq, frame=Frame.GLOBAL_RELATIVE_ALT_INT, command=COMMANDS[item["command"]],
                                 x=round(lat * 1e7), y=round(lon * 1e7), z=z))
    return items


@dataclass
class Timed:
    """What one vehicle said, each on its own clock (ms): the newest position's time when it came."""

    clock_ms: int | None = None
    start_ms: int | None = None
    armed: bool = False
    reached: dict[int, int] = field(default_factory=dict)
    steps: list[tuple[int, int]] = field(default_factory=list)      # (seq, ms) at each change
    landed: list[tuple[int, int]] = field(default_factory=list)     # (state, ms) at each change
    disarmed_ms: int | None = None
    positions: int = 0

    def heard(self, message) -> None:
        if isinstance(message, GlobalPositionInt):
            self.clock_ms, self.positions = message.time_boot_ms, self.positions + 1
        elif self.clock_ms is None:
            return
        elif isinstance(message, CommandAck) and message.command == mavlink.MAV_CMD_MISSION_START:
            self.start_ms = self.clock_ms
        elif self.start_ms is None:
            return
        elif isinstance(message, MissionItemReached):
            self.reached.setdefault(message.seq, self.clock_ms)
        elif isinstance(message, MissionCurrent) and (not self.steps or self.steps[-1][0] != message.seq):
            self.steps.append((message.seq, self.clock_ms))
        elif isinstance(message, ExtendedSysState) and (not self.landed or self.landed[-1][0] != message.landed_state):
            self.landed.append((message.landed_state, self.clock_ms))
        elif isinstance(message, Heartbeat):
            armed = bool(message.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if self.armed and not armed and self.disarmed_ms is None:
                self.disarmed_ms = self.clock_ms
            self.armed = armed

    def item_times(self, items: list[MissionItem]) -> dict[int, float]:
        """fly_sitl.py's reach time of every item, seconds from MISSION_START accepted."""
        times = dict(self.reached)
        for item in items[1:-1]:
            if item.seq not in times:
                later = [ms for seq, ms in self.reached.items() if seq > item.seq]
                later += [ms for (seq, _), (after, ms) in zip(self.steps, self.steps[1:]) if seq <= item.seq < after]
                if later:
                    times[item.seq] = min(later)
        lift = next((k for k, (state, _) in enumerate(self.landed) if state != mavlink.MAV_LANDED_STATE_ON_GROUND), None)
        if lift is not None:
            times.setdefault(items[-1].seq, next((ms for state, ms in self.landed[lift:]
                                                  if state == mavlink.MAV_LANDED_STATE_ON_GROUND), None))
        return {seq: (ms - self.start_ms) / 1000 for seq, ms in times.items() if ms is not None}


class Ground:
    """One UDP ground station for every vehicle behind the peer."""

    def __init__(self, peer: Peer) -> None:
        self.mav, self.parser = new_mav(255, 190), new_mav(255, 190)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect((HOST, peer.port))
        self.sock.settimeout(0.05)

    def send(self, message) -> None:
        pm = encode(message, self.mav)
        self.sock.send(pm.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256

    def receive(self):
        """The decoded messages of one datagram (``[(source, message)]``), [] when none came."""
        try:
            data = self.sock.recv(65535)
        except (socket.timeout, ConnectionRefusedError):
            return []
        return [d for m in self.parser.parse_buffer(data) or () if m.get_type() != "BAD_DATA"
                and (d := decode(m)) is not None]

    def upload(self, system: int, items: list[MissionItem]) -> None:
        self.send(MissionCount(system, 1, len(items), 0))
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            for source, m in self.receive():
                if source.system != system:
                    continue
                if isinstance(m, (MissionRequest, MissionRequestInt)):
                    self.send(MissionItemInt(system, 1, items[m.seq]))
                elif isinstance(m, MissionAck):
                    assert m.type == 0, m
                    return
        raise AssertionError(f"system {system}: no MISSION_ACK")


@pytest.fixture(scope="module")
def flown():
    """Every calibration flight flown on the stub: ``[(flight, items, Timed)]``."""
    flights = _flights()
    missions = [mission_items(f) for f in flights]
    systems = range(1, len(flights) + 1)
    with Peer("ardupilot", system_id=tuple(systems), home=HOME, speedup=SPEEDUP) as peer:
        ground = Ground(peer)
        ground.send(Heartbeat(6, 8))
        timed = {s: Timed() for s in systems}
        for system, items in zip(systems, missions):
            ground.upload(system, items)
            for msg_id, hz in RATES.items():
                ground.send(CommandLong(system, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 1e6 / hz))
        def listen(until: float, done=lambda: False) -> None:
            while time.monotonic() < until and not done():
                for source, message in ground.receive():
                    if source.system in timed:
                        timed[source.system].heard(message)

        # one after the other (the peer plans each flight in its pump): arm, start as long after as the
        # real one was started, wait for the start's acknowledgement
        for system, flight in zip(systems, flights):
            ground.send(CommandLong(system, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0))
            listen(time.monotonic() + flight["path"]["armed_s"] / SPEEDUP)
            ground.send(CommandLong(system, 1, mavlink.MAV_CMD_MISSION_START, 0, 0.0, 0.0))
            listen(time.monotonic() + 5.0, lambda: timed[system].start_ms is not None)
        longest = max(f["flown_s"] for f in flights)
        listen(time.monotonic() + 1.5 * longest / SPEEDUP + 10,
               lambda: all(t.disarmed_ms is not None for t in timed.values()))
        ground.sock.close()
    return [(f, items, timed[s]) for f, items, s in zip(flights, missions, systems)]


def test_every_item_of_the_35_flights_is_reached_within_5_percent_of_when_the_real_arducopter_reached_it(flown):
    misses = []
    for flight, items, timed in flown:
        assert timed.start_ms is not None and timed.disarmed_ms is not None, flight["id"]
        times = timed.item_times(items)
        for item in flight["per_item"]:
            ours, real = times.get(item["seq"]), item["flown_s"]
            if ours is None or abs(ours - real) > WITHIN * real:
                misses.append((flight["scenario"], flight["id"], item["seq"], item["command"], ours, real))
    assert misses == []
    print(f"35 flights, {sum(len(f['per_item']) for f, _, _ in flown)} items: largest |stub - real| / real "
          f"{max(_errors(flown)):.2%}")


def _errors(flown):
    for flight, items, timed in flown:
        times = timed.item_times(items)
        yield from (abs(times[i["seq"]] - i["flown_s"]) / i["flown_s"] for i in flight["per_item"])


def test_the_takeoff_and_the_landing_go_unreported_as_on_the_real_arducopter(flown):
    """The DO_CHANGE_SPEED overwrites the NAV_TAKEOFF's MISSION_ITEM_REACHED (one pending index per link);
    NAV_LAND is never reported (ModeAuto::verify_land disarms instead): both as the real flights."""
    for flight, items, timed in flown:
        takeoff, land = items[1].seq, items[-1].seq
        assert takeoff not in timed.reached and land not in timed.reached, flight["id"]
        assert sorted(timed.reached) == [i.seq for i in items[2:-1]], flight["id"]
        (landing, began), (last, _) = timed.landed[-2:]                  # sampled at 1 Hz, as asked
        assert (landing, last) == (mavlink.MAV_LANDED_STATE_LANDING, mavlink.MAV_LANDED_STATE_ON_GROUND)
        assert timed.disarmed_ms > began
