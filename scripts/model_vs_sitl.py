"""The autopilot model (``planner.flight.autopilot``) against the missions flown on ArduCopter SITL.

No flying: every flight recorded by ``scripts/fly_sitl.py`` in ``docs/calibration/arducopter-*.json``
(35 flights: all 15 drones of simulation-2 and the first 20 of city) is flown again by the model::

    python scripts/model_vs_sitl.py                     # writes docs/calibration/model-vs-sitl.json
    python scripts/model_vs_sitl.py --out /tmp/x.json

For each flight:

1. **The mission as flown.** The item list and every position are the flight record's (what was
   uploaded and read back: the NAV_TAKEOFF, NAV_WAYPOINT and NAV_LAND positions to 1e-7 degrees).
   What the record does not hold (each ``DO_CHANGE_SPEED``'s speed, each waypoint's delay, the
   altitude frame) comes from the mission the project builds for the drone again, as fly_sitl.py
   built it (``zsp.jobs.plan_routes`` with the Dijkstra route, ``zsp.jobs.mission_builder`` for
   ArduPilot); a rebuilt mission that differs from the flown one in any command or position stops
   the script. Positions become local metres from home (``planner.airspace.geo.LocalProjection`` at
   the record's home); the NAV_TAKEOFF climbs on the spot (``ModeAuto::takeoff_start``), so its
   point is straight above home. A ``DO_CHANGE_SPEED`` sets the speed of every leg after it
   (``fly_path``'s ``speeds_m_s``), a waypoint's ``param1`` is its hold.
2. **The model.** ``fly_path(points, speeds, params=SITL_DEFAULTS, holds_s=holds, armed_s=armed)``
   with ``armed`` the vehicle seconds from the (last) arm command to MISSION_START accepted (the
   record's ``events_s.arm_command``; the motors' ground-idle ramp depends on it, and it is reached
   after 0.33 s, so only the shortest waits differ from ``armed_s = inf``).
3. **The same definitions and origin as fly_sitl.py.** Times are seconds from MISSION_START
   accepted. NAV_TAKEOFF: ``takeoff_s`` (the record fills the unreported MISSION_ITEM_REACHED with
   the ``DO_CHANGE_SPEED`` done in the same instant); a ``DO_`` command: the time of the NAV item
   before it (``AP_Mission`` starts it when that completes); NAV_WAYPOINT: its ``reached_s``;
   NAV_LAND: ``landed_s`` (the record's is the land detector's verdict, EXTENDED_SYS_STATE on
   ground). The total, the record's ``flown_s``, is MISSION_START to the touchdown, "the first
   moment of the landing the altitude is within 0.15 m of where the vehicle comes to rest": the
   model's vehicle follows its target exactly and descends the last metres at ``LAND_SPEED``, so
   that is ``touchdown_s - 0.15 m / LAND_SPEED`` (0.3 s before its ``touchdown_s``, the target on
   the ground; both are kept).

Compared: per flight the flown and modelled totals and their ratio, with the plan's constant-speed
model (``planner.flight.model``: the route's modal ``duration_s`` and each item's modal
``planned_s``, as recorded) beside it; over all items with a reach time (the NAV_TAKEOFF and the
``DO_CHANGE_SPEED`` after it share one), the mean and largest absolute error of the reach times,
the mean signed error (model minus flown), and the fractions within 1 s and within 2 % of the
elapsed (flown) time. The flown times are the vehicle's clock at 0.1 s resolution (at most 0.1 s
early). Output: ``docs/calibration/model-vs-sitl.json`` (written atomically, with every flight's
fly_path inputs so that it can be flown again without the planner), a table on stdout and, last, one
line of JSON (the summary).
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:                        # run as a file from anywhere: the project's packages
    sys.path.insert(0, str(ROOT))

from missions._files import write_atomically                       # noqa: E402
from planner.airspace.geo import LocalProjection                    # noqa: E402
from planner.flight.autopilot import SITL_DEFAULTS, NavParameters, fly_path   # noqa: E402

CALIBRATION = ROOT / "docs" / "calibration"
OUT = CALIBRATION / "model-vs-sitl.json"
ROUTE = "dijkstra"                       # what fly_sitl.py flew (``zsp upload``'s default)
NAV = ("NAV_TAKEOFF", "NAV_WAYPOINT", "NAV_LAND")
#: scripts/fly_sitl.py: the touchdown is the first moment the altitude is within this of its rest.
TOUCHDOWN_WITHIN_M = 0.15
#: The thresholds of the item figures: absolute seconds, and the fraction of the elapsed time.
WITHIN_S, WITHIN_FRACTION = 1.0, 0.02
#: Position agreement between the rebuilt and the flown mission (the record rounds to 1e-7 deg).
_DEG_TOL, _ALT_TOL = 1.5e-7, 1e-3


class MismatchError(Exception):
    """The mission rebuilt now is not the one flown (the planner or mission builder changed)."""


# --- the flights --------------------------------------------------------------------------------

def flight_files(calibration: Path = CALIBRATION) -> list[Path]:
    """The fly_sitl.py records: ``arducopter-<scenario>.json`` holding ``drones``."""
    paths = []
    for path in sorted(calibration.glob("arducopter-*.json")):
        doc = json.loads(path.read_text())
        if isinstance(doc, dict) and "drones" in doc:
            paths.append(path)
    return paths


def flown(record: Mapping[str, Any]) -> bool:
    """A flight that can be compared: flown to the end, every item timed."""
    return (record.get("status") == "ok" and record.get("flown_s") is not None
            and all(i.get("reached_s") is not None for i in record.get("reached", ())))


def rebuilt_missions(scenario_name: str, drones: Iterable[str]) -> dict[str, Any]:
    """The ArduPilot mission of each drone, built as scripts/fly_sitl.py built the one it flew."""
    from missions.items import Flavour
    from zsp.jobs import mission_builder, plan_routes
    from zsp.scenario import load_scenario

    wanted = set(drones)
    scenario = load_scenario(scenario_name)
    missions = {}
    for routed in plan_routes(scenario, ROUTE):
        if routed.drone.id in wanted and routed.route is not None:
            build = mission_builder(scenario, routed.drone, routed.route, back=routed.plan.back)
            missions[routed.drone.id] = build(Flavour.ARDUPILOT)
    return missions


def mission_extras(record: Mapping[str, Any], mission: Any) -> dict[str, dict[int, float]]:
    """From the rebuilt ``mission``: each DO_CHANGE_SPEED's speed and each waypoint's hold by seq,
    and the altitude offset of each position item (home's AMSL altitude in an AMSL frame, else 0),
    after checking that its commands and positions are the flown ones."""
    from missions.items import Command, Frame

    items, flown_items = mission.real_items, record["reached"]
    if len(items) != len(flown_items):
        raise MismatchError(f"{record['id']}: rebuilt mission has {len(items)} items, {len(flown_items)} were flown")
    speeds, holds, offsets = {}, {}, {}
    for item, done in zip(items, flown_items):
        name = Command(item.command).name
        if item.seq != done["seq"] or name != done["command"]:
            raise MismatchError(f"{record['id']}: item {done['seq']} was {done['command']}, rebuilt {item.seq} {name}")
        if done["position"] is not None:
            lat, lon, alt = done["position"]
            if (abs(item.x / 1e7 - lat) > _DEG_TOL or abs(item.y / 1e7 - lon) > _DEG_TOL
                    or abs(float(item.z) - alt) > _ALT_TOL):
                raise MismatchError(f"{record['id']}: item {done['seq']} flown at {done['position']}, rebuilt at "
                                    f"{[item.x / 1e7, item.y / 1e7, item.z]}")
            amsl = item.frame in (Frame.GLOBAL, Frame.GLOBAL_INT)
            offsets[item.seq] = float(record["home"][2]) if amsl else 0.0
        if item.command == Command.DO_CHANGE_SPEED:
            speeds[item.seq] = float(item.param2)
        elif item.command == Command.NAV_WAYPOINT:
            holds[item.seq] = float(item.param1)
    return {"speeds": speeds, "holds": holds, "offsets": offsets}


def path_inputs(record: Mapping[str, Any], speeds: Mapping[int, float], holds: Mapping[int, float],
                offsets: Mapping[int, float] | None = None) -> dict:
    """``fly_path``'s inputs for a flown mission: ``points`` (local metres from home, z up),
    ``speeds_m_s`` per leg (``None``: ``WPNAV_SPEED``), ``holds_s`` per point, ``armed_s``, and
    ``point_of_item`` (for each mission item, the path point whose time is its own)."""
    offsets = offsets or {}
    projection = LocalProjection(*record["home"][:2])
    points: list[list[float]] = [[0.0, 0.0, 0.0]]
    leg_speeds: list[float | None] = []
    hold: list[float] = [0.0]
    point_of_item: list[int] = []
    speed = None
    for item in record["reached"]:
        command = item["command"]
        if command in NAV:
            lat, lon, alt = item["position"]
            if command == "NAV_TAKEOFF":
                x = y = 0.0                                   # ModeAuto::takeoff_start climbs on the spot
            else:
                x, y = (float(c) for c in projection.to_xy([(lat, lon)])[0])
            points.append([round(x, 3), round(y, 3), round(alt - offsets.get(item["seq"], 0.0), 3)])
            leg_speeds.append(speed)
            hold.append(holds.get(item["seq"], 0.0) if command == "NAV_WAYPOINT" else 0.0)
        elif item["command"] == "DO_CHANGE_SPEED" and item["seq"] in speeds and speeds[item["seq"]] > 0:
            speed = speeds[item["seq"]]                        # -1 (or 0): no change
        point_of_item.append(len(points) - 1)
    return {"points": points, "speeds_m_s": leg_speeds, "holds_s": hold,
            "armed_s": max(0.0, -float(record["events_s"]["arm_command"])), "point_of_item": point_of_item}


def model_flight(inputs: Mapping[str, Any], params: NavParameters = SITL_DEFAULTS):
    """The model's flight of ``inputs``: ``(AutopilotFlight, item times, total)`` in seconds from
    MISSION_START, the total as fly_sitl.py defines ``flown_s``."""
    flight = fly_path(inputs["points"], inputs["speeds_m_s"], params=params, holds_s=inputs["holds_s"],
                      armed_s=inputs["armed_s"])
    times = [flight.reached_s[k] for k in inputs["point_of_item"]]
    total = flight.touchdown_s - TOUCHDOWN_WITHIN_M / params.land_speed
    return flight, times, total


# --- the comparison -----------------------------------------------------------------------------

def item_figures(pairs: Sequence[tuple[float, float]]) -> dict:
    """Over ``(model, flown)`` reach times: mean / max absolute and mean signed error (model minus
    flown), and the fractions within :data:`WITHIN_S` and :data:`WITHIN_FRACTION` of the flown time."""
    if not pairs:
        return {"items": 0}
    errors = [m - f for m, f in pairs]
    return {"items": len(pairs),
            "mean_abs_error_s": round(statistics.fmean(abs(e) for e in errors), 3),
            "max_abs_error_s": round(max(abs(e) for e in errors), 3),
            "mean_error_s": round(statistics.fmean(errors), 3),
            "within_1s": round(sum(abs(e) <= WITHIN_S for e in errors) / len(errors), 4),
            "within_2pct": round(sum(abs(m - f) <= WITHIN_FRACTION * f for m, f in pairs) / len(pairs), 4)}


def compare(scenario: str, record: Mapping[str, Any], inputs: Mapping[str, Any],
            params: NavParameters = SITL_DEFAULTS) -> dict:
    """One flight: every item's flown, modelled and planned (constant-speed, modal) time, and figures."""
    flight, times, total = model_flight(inputs, params)
    items, model_pairs, plan_pairs = [], [], []
    for item, model_s in zip(record["reached"], times):
        flown_s, plan_s = float(item["reached_s"]), float(item["planned_s"][1])
        items.append({"seq": item["seq"], "command": item["command"], "flown_s": flown_s,
                      "model_s": round(model_s, 3), "error_s": round(model_s - flown_s, 3),
                      "plan_modal_s": plan_s, "source": item.get("source")})
        model_pairs.append((model_s, flown_s))
        plan_pairs.append((plan_s, flown_s))
    flown_total = float(record["flown_s"])
    modal = float(record["plan"]["duration_s"]["modal"])
    errors = [i["error_s"] for i in items]
    commands = [i["command"] for i in items]
    takeoff = commands.index("NAV_TAKEOFF")
    waypoints = [k for k, c in enumerate(commands) if c == "NAV_WAYPOINT"]
    land = commands.index("NAV_LAND")
    phases = None
    if waypoints:
        first, last = waypoints[0], waypoints[-1]
        phases = {"takeoff": errors[takeoff], "first_waypoint": round(errors[first] - errors[takeoff], 3),
                  "en_route": round(errors[last] - errors[first], 3), "landing": round(errors[land] - errors[last], 3),
                  "en_route_waypoints": len(waypoints) - 1}
    return {
        "scenario": scenario, "id": record["id"], "layer": record.get("layer"), "items": len(items),
        "flown_s": flown_total, "model_s": round(total, 3), "model_over_flown": round(total / flown_total, 4),
        "model_minus_flown_s": round(total - flown_total, 3),
        "plan_modal_s": modal, "modal_over_flown": round(modal / flown_total, 4),
        "model_touchdown_s": round(flight.touchdown_s, 3), "model_landed_s": round(flight.landed_s, 3),
        "model_liftoff_s": round(flight.liftoff_s, 3), "flown_liftoff_s": record["events_s"].get("liftoff"),
        "model_items": item_figures(model_pairs), "plan_items": item_figures(plan_pairs),
        "error_by_phase_s": phases,
        "path": {k: inputs[k] for k in ("armed_s", "points", "speeds_m_s", "holds_s", "point_of_item")},
        "per_item": items,
    }


def _fit(xs: Sequence[float], ys: Sequence[float]) -> dict | None:
    """Least squares ``y = slope × x + intercept``."""
    n = len(xs)
    if n < 3 or max(xs) - min(xs) <= 0:
        return None
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
    return {"slope": round(slope, 4), "intercept": round(my - slope * mx, 3), "n": n}


def summary(flights: Sequence[dict], params: NavParameters = SITL_DEFAULTS) -> dict:
    """The figures over ``flights``: totals, every item, the error by phase."""
    if not flights:
        return {"flights": 0}
    model_pairs = [(i["model_s"], i["flown_s"]) for f in flights for i in f["per_item"]]
    plan_pairs = [(i["plan_modal_s"], i["flown_s"]) for f in flights for i in f["per_item"]]
    ratios = [f["model_over_flown"] for f in flights]
    modal = [f["modal_over_flown"] for f in flights]
    phased = [f["error_by_phase_s"] for f in flights if f["error_by_phase_s"]]
    waypoints = sum(p["en_route_waypoints"] for p in phased)
    return {
        "flights": len(flights),
        "model_over_flown": {"mean": round(statistics.fmean(ratios), 4), "min": min(ratios), "max": max(ratios)},
        "model_minus_flown_s": {"mean": round(statistics.fmean(f["model_minus_flown_s"] for f in flights), 2),
                                "min": min(f["model_minus_flown_s"] for f in flights),
                                "max": max(f["model_minus_flown_s"] for f in flights)},
        "modal_over_flown": {"mean": round(statistics.fmean(modal), 4), "min": min(modal), "max": max(modal)},
        "model_items": item_figures(model_pairs),
        "plan_items": item_figures(plan_pairs),
        "error_by_phase_s": None if not phased else {
            "takeoff_mean": round(statistics.fmean(p["takeoff"] for p in phased), 2),
            "takeoff_range": [min(p["takeoff"] for p in phased), max(p["takeoff"] for p in phased)],
            "first_waypoint_mean": round(statistics.fmean(p["first_waypoint"] for p in phased), 2),
            "en_route_per_waypoint": round(sum(p["en_route"] for p in phased) / waypoints, 4) if waypoints else None,
            "landing_mean": round(statistics.fmean(p["landing"] for p in phased), 2),
            "landing_range": [min(p["landing"] for p in phased), max(p["landing"] for p in phased)]},
        "diagnostics": diagnostics(flights, params),
    }


def diagnostics(flights: Sequence[dict], params: NavParameters = SITL_DEFAULTS) -> dict:
    """Where the error comes from (figures for the model's owner; nothing here changes the model).

    ``takeoff_error_vs_armed_s``: the NAV_TAKEOFF error against how long the vehicle had been armed
    at MISSION_START (``slope`` near 1: the flown takeoff runs from the arming, not from the start).
    ``flown_liftoff_after_arm_command_s``: the record's liftoff (altitude above 0.2 m) from the arm
    command (the model holds the motors for ArduCopter's ``ARMING_DELAY_SEC``, 2 s after arming,
    then spools them up from rest). ``land_detector_s``: NAV_LAND reached (landed) after the total
    (touchdown), flown and model.
    """
    phased = [f for f in flights if f["error_by_phase_s"]]
    armed = [f["path"]["armed_s"] for f in phased]
    takeoff = [f["error_by_phase_s"]["takeoff"] for f in phased]
    liftoff = [f["flown_liftoff_s"] + f["path"]["armed_s"] for f in flights if f["flown_liftoff_s"] is not None]
    land = [next(i for i in f["per_item"] if i["command"] == "NAV_LAND") for f in flights]
    flown_after = [i["flown_s"] - f["flown_s"] for i, f in zip(land, flights)]
    model_after = [i["model_s"] - f["model_s"] for i, f in zip(land, flights)]

    def spread(values: Sequence[float]) -> dict | None:
        return None if not values else {"mean": round(statistics.fmean(values), 3), "min": round(min(values), 3),
                                        "max": round(max(values), 3)}

    return {"takeoff_error_vs_armed_s": _fit(armed, takeoff),
            "flown_liftoff_after_arm_command_s": spread(liftoff),
            "land_detector_s": {"flown": spread(flown_after), "model": spread(model_after)}}


def document(files: Sequence[Path], flights: Sequence[dict], params: NavParameters) -> dict:
    sources = []
    for path in files:
        doc = json.loads(path.read_text())
        sources.append({"file": path.name, "scenario": doc["scenario"], "produced": doc["produced"].get("date"),
                        "firmware": doc["produced"].get("firmware", {}).get("banner"),
                        "flights": sum(1 for f in flights if f["scenario"] == doc["scenario"])})
    scenarios = sorted({f["scenario"] for f in flights})
    return {
        "produced": {"by": "scripts/model_vs_sitl.py", "model": "planner.flight.autopilot.fly_path",
                     "params": "planner.flight.autopilot.SITL_DEFAULTS", "route": ROUTE, "sources": sources},
        "definitions": {
            "time_origin": "MISSION_START accepted (scripts/fly_sitl.py), vehicle clock, 0.1 s resolution",
            "total": f"touchdown: the altitude within {TOUCHDOWN_WITHIN_M} m of its rest; model: touchdown_s - "
                     f"{TOUCHDOWN_WITHIN_M} m / LAND_SPEED",
            "items": "NAV_TAKEOFF takeoff_s, DO_* the NAV item before, NAV_WAYPOINT reached_s, NAV_LAND landed_s "
                     "(land detector)",
            "error": "model minus flown (s); within_2pct: |error| <= 2 % of the flown reach time",
            "plan": "the constant-speed model: the route's modal duration_s and each item's modal planned_s",
        },
        "nav_parameters": asdict(params),
        "summary": {"all": summary(flights, params),
                    **{s: summary([f for f in flights if f["scenario"] == s], params) for s in scenarios}},
        "flights": list(flights),
    }


# --- output -------------------------------------------------------------------------------------

_LEAF_LIST = re.compile(r"\[\s+([^\[\]{}]*?)\s+\]")


def write_json(path: Path, doc: dict) -> Path:
    """``doc`` written atomically, indented, each innermost list on one line (as fly_sitl.py does)."""
    text = _LEAF_LIST.sub(lambda m: "[" + re.sub(r",\s+", ", ", m.group(1)) + "]", json.dumps(doc, indent=1))
    return write_atomically(path, text + "\n")


def table(flights: Sequence[dict], totals: Mapping[str, dict]) -> str:
    head = (f"{'scenario':<13} {'drone':<10} {'items':>5} {'flown':>7} {'model':>7} {'mod/fl':>7} {'modal':>7} "
            f"{'pl/fl':>6} {'MAE':>5} {'max':>5} {'<=1s':>5} {'<=2%':>5} {'pl MAE':>6}")
    lines = [head, "-" * len(head)]
    for f in flights:
        m, p = f["model_items"], f["plan_items"]
        lines.append(f"{f['scenario']:<13} {f['id']:<10} {f['items']:>5} {f['flown_s']:>7.1f} {f['model_s']:>7.1f} "
                     f"{f['model_over_flown']:>7.3f} {f['plan_modal_s']:>7.1f} {f['modal_over_flown']:>6.3f} "
                     f"{m['mean_abs_error_s']:>5.2f} {m['max_abs_error_s']:>5.2f} {m['within_1s']:>5.2f} "
                     f"{m['within_2pct']:>5.2f} {p['mean_abs_error_s']:>6.1f}")
    lines.append("-" * len(head))
    for name, s in totals.items():
        m, p = s["model_items"], s["plan_items"]
        lines.append(f"{name:<13} {s['flights']:>3} flights, {m['items']} items: model/flown "
                     f"{s['model_over_flown']['mean']:.3f} ({s['model_over_flown']['min']:.3f}-"
                     f"{s['model_over_flown']['max']:.3f}), items MAE {m['mean_abs_error_s']:.2f} s, max "
                     f"{m['max_abs_error_s']:.2f} s, bias {m['mean_error_s']:+.2f} s, within 1 s {m['within_1s']:.1%}, "
                     f"within 2 % {m['within_2pct']:.1%} | constant speed: modal/flown "
                     f"{s['modal_over_flown']['mean']:.3f}, items MAE {p['mean_abs_error_s']:.1f} s, "
                     f"within 2 % {p['within_2pct']:.1%}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calibration", type=Path, default=CALIBRATION, help="where the arducopter-*.json are")
    parser.add_argument("--out", type=Path, default=None, help=f"default: {OUT.relative_to(ROOT)}")
    args = parser.parse_args(argv)
    out = args.out if args.out is not None else args.calibration / OUT.name
    files = flight_files(args.calibration)
    if not files:
        print(f"model_vs_sitl: no arducopter-*.json flight records in {args.calibration}", file=sys.stderr)
        print(json.dumps({"error": "no flight records"}))
        return 2
    flights, skipped, problems = [], [], []
    for path in files:
        doc = json.loads(path.read_text())
        scenario = doc["scenario"]
        records = [r for r in doc["drones"] if flown(r)]
        skipped += [f"{scenario}/{r['id']}" for r in doc["drones"] if not flown(r)]
        missions = rebuilt_missions(scenario, [r["id"] for r in records])
        for record in records:
            mission = missions.get(record["id"])
            try:
                if mission is None:
                    raise MismatchError(f"{record['id']}: no mission can be built now")
                extras = mission_extras(record, mission)
            except MismatchError as exc:
                problems.append(f"{scenario}/{exc}")
                continue
            inputs = path_inputs(record, extras["speeds"], extras["holds"], extras["offsets"])
            flights.append(compare(scenario, record, inputs, SITL_DEFAULTS))
    if problems:
        print("model_vs_sitl: the missions built now are not the ones flown (fly them again with "
              "scripts/fly_sitl.py):\n  " + "\n  ".join(problems), file=sys.stderr)
        print(json.dumps({"error": "rebuilt missions differ from the flown ones", "flights": problems}))
        return 1
    doc = document(files, flights, SITL_DEFAULTS)
    write_json(out, doc)
    print(table(flights, doc["summary"]))
    if skipped:
        print(f"not compared (not flown to the end): {', '.join(skipped)}")
    shown = out.relative_to(ROOT) if out.is_relative_to(ROOT) else out
    line = {"json": str(shown), **{k: doc["summary"]["all"][k] for k in
                                   ("flights", "model_over_flown", "modal_over_flown", "model_items", "plan_items")}}
    print(json.dumps(line))
    return 0


if __name__ == "__main__":
    sys.exit(main())
