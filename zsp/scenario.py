"""The whole scenario file, each part read by the package that owns it.

The planner reads the airspace and the flights (:func:`planner.scenario.load_scenario`),
:mod:`missions.settings` the ``mission`` section, and this module the drones' vehicles: their
MAVLink system id, their link URL and the autopilot flavour a mission is built for when no
HEARTBEAT says otherwise; and the ``monitor`` section: how ``zsp fly`` watches the flights (the
telemetry rate) and answers one that falls out of conformance (:class:`gateway.response.Policy`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from gateway.errors import GatewayInputError
from gateway.link import parse_url
from gateway.response import Policy
from gateway.telemetry import DEFAULT_RATE_HZ
from missions.items import Flavour, Home
from missions.settings import SCENARIO_SECTION, MissionSettings, parse_mission_settings
from planner.deconflict.scenario import FLIGHT_FIELDS, SECTION as DECONFLICTION, DeconflictionSpec, parse_deconfliction
from planner.errors import FlightModelError
from planner.fields import Bound, FieldReader, join
from planner.scenario import Drone, Scenario as Airspace, ScenarioDocument, parse_scenario, read_scenario_document
from zsp.errors import AppInputError

__all__ = ["Scenario", "Vehicle", "Monitor", "load_scenario", "firmware_of", "VEHICLE_FIELDS", "MONITOR"]

#: The top-level section of the flights' monitor, and the bounds of its telemetry rate (Hz).
MONITOR = "monitor"
RATE_HZ = Bound(0.2, 50.0, "Hz")

#: The drone fields this module owns.
VEHICLE_FIELDS = frozenset({"system_id", "link", "flavour"})
_FLAVOURS = [flavour.value for flavour in Flavour]
#: The vehicle flavour of each aircraft firmware (planner.flight.options.FIRMWARES), and back.
_FIRMWARE_FLAVOURS = {"arducopter": Flavour.ARDUPILOT, "px4": Flavour.PX4}
_FIRMWARE_OF = {flavour.value: firmware for firmware, flavour in _FIRMWARE_FLAVOURS.items()}


@dataclass(frozen=True, slots=True)
class Vehicle:
    """What flies a drone's missions: its MAVLink system id, link URL (if the file gives one), flavour.

    A drone without a ``system_id`` is a planning-only flight (planned, deconflicted, exported to files,
    never uploaded): a fleet has at most 255 system ids, a planning demand may hold many more drones.
    """

    system_id: int | None
    link: str | None = None
    flavour: Flavour = Flavour.ARDUPILOT


@dataclass(frozen=True, slots=True)
class Monitor:
    """How ``zsp fly`` watches the flights: ``response`` (``alert``, ``hold``, ``return`` or ``land``) answers a
    flight that falls out of conformance, ``rate_hz`` is the telemetry rate asked of each vehicle."""

    response: Policy = Policy.ALERT
    rate_hz: float = DEFAULT_RATE_HZ


@dataclass(frozen=True, slots=True)
class Scenario:
    """A scenario file: ``airspace`` (the planner's part), mission settings, each drone's vehicle, deconfliction."""

    airspace: Airspace
    mission: MissionSettings
    vehicles: Mapping[str, Vehicle]
    deconfliction: DeconflictionSpec = DeconflictionSpec()
    monitor: Monitor = Monitor()

    @property
    def name(self) -> str:
        return self.airspace.name

    @property
    def source(self) -> str:
        return self.airspace.source

    @property
    def network(self):
        return self.airspace.network

    @property
    def drones(self) -> tuple[Drone, ...]:
        return self.airspace.drones

    @property
    def no_fly(self):
        return self.airspace.no_fly

    @property
    def aircraft(self):
        return self.airspace.aircraft

    @property
    def winds(self):
        return self.airspace.winds

    @property
    def flight(self):
        return self.airspace.flight

    def aircraft_of(self, drone: Drone):
        """The aircraft type that flies ``drone``."""
        return self.airspace.aircraft_of(drone)

    def vehicle(self, drone: Drone | str) -> Vehicle:
        """The vehicle of a drone (or drone id)."""
        return self.vehicles[drone if isinstance(drone, str) else drone.id]

    def takeoff(self, drone: Drone) -> Home:
        """Where the drone's missions take off: its origin, as their home (on the ground, in the network's
        altitude reference), which is where its vehicle must stand (:mod:`gateway.home`)."""
        node = (drone.layer, drone.origin)
        position = self.network.graph.nodes[node]
        return Home.on_grid(position["lat"], position["lon"], self.network.ground(node))

    def only(self, drone_ids: Sequence[str] | None) -> Scenario:
        """The same scenario with only the drones ``drone_ids`` names (all when ``None`` or empty)."""
        if not drone_ids:
            return self
        known = {d.id for d in self.drones}
        unknown = [d for d in drone_ids if d not in known]
        if unknown:
            shown = sorted(known)[:10]
            raise AppInputError(f"--drone: no drone {unknown[0]!r} in {self.source}; drones are "
                                f"{shown}{' ...' if len(known) > 10 else ''}")
        drones = tuple(d for d in self.drones if d.id in set(drone_ids))
        return replace(self, airspace=replace(self.airspace, drones=drones),
                       vehicles={d.id: self.vehicles[d.id] for d in drones})

    def first_drones(self, count: int) -> Scenario:
        """The same scenario with only its first ``count`` drones."""
        drones = self.drones[:count]
        return replace(self, airspace=replace(self.airspace, drones=drones),
                       vehicles={d.id: self.vehicles[d.id] for d in drones})


def firmware_of(flavour: Flavour) -> str | None:
    """The aircraft firmware (:data:`planner.flight.options.FIRMWARES`) a vehicle of ``flavour`` runs; None for
    a generic one."""
    return _FIRMWARE_OF.get(flavour.value)


def load_scenario(spec: str | Path | Mapping | ScenarioDocument) -> Scenario:
    """Load a whole scenario from a JSON file path, a dict, the name of a bundled scenario, or a decoded document."""
    document = read_scenario_document(spec)
    airspace = parse_scenario(document.data, document.source, document.base_dir,
                              other_fields={"": {SCENARIO_SECTION, DECONFLICTION, MONITOR},
                                            "drones": VEHICLE_FIELDS | FLIGHT_FIELDS})
    vehicles = _parse_vehicles(FieldReader(document.source), document.data["drones"], airspace)
    airspace = _firmware_types(airspace, vehicles)
    mission = parse_mission_settings(document.data, document.source)
    airspace = _mission_speed(airspace, document, mission)
    airspace = replace(airspace, flight=replace(airspace.flight, waypoint_tolerance_m=mission.geometry_tolerance_m,
                                                acceptance_radius_m=mission.acceptance_radius_m))
    return Scenario(airspace, mission, dict(zip((d.id for d in airspace.drones), vehicles)),
                    parse_deconfliction(document.data, document.source, airspace),
                    _parse_monitor(FieldReader(document.source), document.data))


def _parse_monitor(r: FieldReader, data: dict) -> Monitor:
    """The ``monitor`` section (every default without one)."""
    obj = r.obj(data.get(MONITOR, {}), MONITOR, {"response", "rate_hz"})
    response = r.get(obj, "response", MONITOR, "string", Policy.ALERT.value)
    policies = [p.value for p in Policy]
    if response not in policies:
        raise r.error(f"{MONITOR}.response", f"expected one of {policies}, got {response!r}")
    return Monitor(Policy(response), r.bounded(obj, "rate_hz", MONITOR, RATE_HZ, DEFAULT_RATE_HZ))


def _mission_speed(airspace: Airspace, document, mission: MissionSettings) -> Airspace:
    """A ``mission.cruise_speed_m_s`` the file gives is the ground speed of every aircraft type whose
    own ``cruise_speed_m_s`` it does not give, so that the flight model times what the missions fly."""
    if "cruise_speed_m_s" not in document.data.get(SCENARIO_SECTION, {}):
        return airspace
    own = document.data.get("aircraft", {})
    types = dict(airspace.aircraft)
    for name, aircraft in types.items():
        if "cruise_speed_m_s" in own.get(name, {}):
            continue
        try:
            types[name] = replace(aircraft, cruise_speed_m_s=mission.cruise_speed_m_s)
        except FlightModelError as exc:
            if any(drone.aircraft == name for drone in airspace.drones):
                raise FieldReader(document.source).error(
                    "mission.cruise_speed_m_s", f"for aircraft {name!r}: {str(exc).split(': ', 1)[-1]}") from None
            del types[name]                         # a type no drone flies is left out rather than refused
    return replace(airspace, aircraft=types)


def _firmware_types(airspace: Airspace, vehicles: Sequence[Vehicle]) -> Airspace:
    """With ``flight.times`` ``autopilot`` each drone is timed as its own vehicle flies: a drone whose
    flavour is the other firmware's than its aircraft type's flies that type as ``NAME@FIRMWARE`` (the
    same airframe with that ``firmware``, and the firmware's default navigation parameters: the type's
    own ``autopilot`` ones are in its firmware's names)."""
    if airspace.flight.times != "autopilot":
        return airspace
    types, drones = dict(airspace.aircraft), []
    for drone, vehicle in zip(airspace.drones, vehicles):
        aircraft = airspace.aircraft_of(drone)
        firmware = _FIRMWARE_OF.get(vehicle.flavour.value, aircraft.firmware)
        if firmware != aircraft.firmware:
            name = f"{aircraft.name}@{firmware}"
            types.setdefault(name, replace(aircraft, name=name, firmware=firmware, autopilot=()))
            drone = replace(drone, aircraft=name)
        drones.append(drone)
    return replace(airspace, aircraft=types, drones=tuple(drones))


def _parse_vehicles(r: FieldReader, items: list, airspace: Airspace) -> list[Vehicle]:
    """Each drone's vehicle; its flavour defaults to its aircraft type's ``firmware`` (ArduPilot for
    ``arducopter``, PX4 for ``px4``)."""
    vehicles: list[Vehicle] = []
    owner: dict[int, int] = {}                 # system id -> the index of the drone that has it
    for i, obj in enumerate(items):  # the planner has checked that each is an object with an id
        where = join("drones", i)
        system_id = r.get(obj, "system_id", where, "integer", None)
        if system_id is not None and not 1 <= system_id <= 255:
            raise r.error(join(where, "system_id"), f"a MAVLink system id is 1..255, got {system_id!r}")
        if system_id is not None:
            j = owner.setdefault(system_id, i)
            if j != i:
                raise r.error(join(where, "system_id"),
                              f"system id {system_id} already used by drone {items[j]['id']!r}")
        firmware = airspace.aircraft_of(airspace.drones[i]).firmware
        flavour = r.get(obj, "flavour", where, "string", _FIRMWARE_FLAVOURS[firmware].value)
        if flavour not in _FLAVOURS:
            raise r.error(join(where, "flavour"), f"unknown flavour {flavour!r}; flavours are {_FLAVOURS}")
        link = r.get(obj, "link", where, "string", None)
        if link is not None:
            try:
                parse_url(link)
            except GatewayInputError as exc:
                raise r.error(join(where, "link"), str(exc)) from None
        vehicles.append(Vehicle(system_id, link, Flavour(flavour)))
    return vehicles
