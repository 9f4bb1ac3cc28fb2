"""Mission upload speed: our gateway against MAVSDK's MissionRaw, and a 50-drone fleet against one.

Against one sitl_stubs peer (PX4 flavour) on loopback per loss level, in the same run. The
peer runs in its own process, as an autopilot would: in ours it would share the GIL with
our ground side (and not with MAVSDK's C++ one), which would bias the comparison.

* ``loss``: upload time of a 100-item mission at 0 %, 10 % and 20 % loss (``--losses``) in both
  directions, our :class:`gateway.protocol.Upload` over a :class:`gateway.link.Link`
  against MAVSDK's ``MissionRaw.upload_mission`` (libmavsdk), each on its own
  connection to its own peer of the same configuration and fault seed (so an upload one
  client abandons cannot leave the vehicle busy for the other), alternating trials;
  after a failed trial the vehicle's transfer timeout is waited out. Discovery is done
  once, before the timings; times are medians of the successful uploads. Goals: no slower at 0 %, at least 2x faster under loss, same success
  rate or better. On bare loopback a round trip is ~0.2 ms, mostly the peer's and the
  client's own CPU, so C++ has an edge a Python client cannot close; ``latency`` repeats
  the 0 % run with 5 ms each way, still far below a telemetry radio's, where the link
  dominates as it does in the field.
* ``fleet``: a whole ``zsp upload`` fleet (upload, verify by download) of 50
  drones with 50 items each behind one peer, against the same for one drone alone, on
  bare loopback and with 5 ms each way. The vehicles send HEARTBEAT once a second, as the
  firmware does, all at the same instant (the harder case for the gateway: every drone
  starts at once); a run is timed from the HEARTBEAT that found its last drone to its
  end, and how long that HEARTBEAT took to come is reported beside (``*_found_s``: up to
  a second, whatever the gateway does). Each row also gives the CPU seconds of the ground
  side (this process) and of the simulated vehicles (their process), and the load average
  at its start: the two share this machine's cores with whatever else runs there.
  Goal: the fleet within 1.2x of one with latency (3x on bare loopback, where nothing
  waits on the link, so 50 drones are 50 times the CPU work of one and concurrency cannot
  hide it).

The last line is one JSON object with every figure.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing
import os
import statistics
import sys
import time
from pathlib import Path

# The repository's packages (not bench/planner.py, which this folder on the path would make "planner") and the
# tests' mission helper.
ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from _gateway_fixtures import mission  # noqa: E402  (the tests' mission helper)

from gateway.fleet import Target, upload_fleet  # noqa: E402
from gateway.driver import transfer, wait_vehicle  # noqa: E402
from gateway.link import Link  # noqa: E402
from gateway.mavsdk_backend import to_mavsdk  # noqa: E402
from gateway.protocol import Upload  # noqa: E402
from missions.items import Flavour, MissionType  # noqa: E402
from sitl_stubs.faults import FaultScript, LinkFaults  # noqa: E402
from sitl_stubs.peer import Peer  # noqa: E402

LOSSES = (0.0, 0.10, 0.20)
LATENCY_S = 0.005
#: The PX4 preset's transfer timeout: after it, a vehicle has dropped an abandoned upload.
VEHICLE_TRANSFER_TIMEOUT_S = 5.5


#: How often the fleet's simulated vehicles send HEARTBEAT: once a second, as the firmware does (ArduPilot
#: ``GCS_MAVLINK::initialise_message_intervals_from_streamrates``, GCS_Common.cpp; PX4 ``Mavlink::task_main``,
#: mavlink_main.cpp: "HEARTBEAT is constant rate stream").
FLEET_HEARTBEAT_S = 1.0


def _serve(conn, flavour: str, kwargs: dict) -> None:
    """Child process: run one sitl peer until the parent says stop, then say the CPU seconds it used since
    it started serving."""
    with Peer(flavour, **kwargs) as peer:
        serving = time.process_time()
        conn.send((peer.url, peer.mavsdk_url))
        conn.recv()
        conn.send(time.process_time() - serving)


@contextlib.contextmanager
def peer_processes(count: int, flavour: str = "px4", cpu_s: list | None = None, **kwargs):
    """``count`` sitl peers of one configuration, each in its own child process, started together (not
    one after another: a process takes most of a second to start); yields their (our URL, MAVSDK's URL).
    ``cpu_s`` gets the CPU seconds each used once stopped."""
    context = multiprocessing.get_context("spawn")
    started = []
    try:
        for _ in range(count):
            parent, child = context.Pipe()
            process = context.Process(target=_serve, args=(child, flavour, kwargs), daemon=True)
            process.start()
            started.append((parent, process))
        urls = []
        for parent, _ in started:
            if not parent.poll(30):
                raise RuntimeError("the sitl peer process did not start")
            urls.append(parent.recv())
        yield urls
    finally:
        for parent, process in started:
            with contextlib.suppress(OSError, EOFError):   # a peer that died cannot be told to stop
                parent.send("stop")
                if cpu_s is not None and parent.poll(10):
                    cpu_s.append(parent.recv())
            process.join(10)


@contextlib.contextmanager
def peer_process(flavour: str = "px4", cpu_s: list | None = None, **kwargs):
    """A sitl peer in a child process; yields (our URL, MAVSDK's URL)."""
    with peer_processes(1, flavour, cpu_s, **kwargs) as (urls,):
        yield urls


class MavsdkClient:
    """MAVSDK as the ground station: one connection, the peer's system found once."""

    def __init__(self, url: str) -> None:
        from mavsdk import ComponentType, Configuration, Mavsdk, log_subscribe
        from mavsdk.plugins.mission_raw.mission_raw import MissionRaw

        log_subscribe(lambda *args: True)   # keep MAVSDK's console quiet
        self.config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        self.instance = Mavsdk(self.config)
        self.instance.add_any_connection(url)
        system = self.instance.first_autopilot(10.0)
        if system is None:
            raise RuntimeError(f"MAVSDK found no autopilot on {url}")
        self.raw = MissionRaw(system)
        self.failures: dict[str, int] = {}

    def upload(self, items) -> bool:
        from mavsdk.plugins.mission_raw.mission_raw import MissionRawError

        try:
            self.raw.upload_mission([to_mavsdk(i) for i in items])
        except MissionRawError as exc:
            self.failures[exc.result.name] = self.failures.get(exc.result.name, 0) + 1
            return False
        return True

    def close(self) -> None:
        self.instance.destroy()
        self.config.destroy()


def _timed(upload) -> tuple[float, bool]:
    start = time.perf_counter()
    ok = upload()
    return time.perf_counter() - start, ok


def bench_loss(loss: float, items: int, trials: int, seed: int, latency_s: float = 0.0) -> dict:
    link_faults = LinkFaults(loss=loss, latency_s=latency_s)
    faults = FaultScript(seed=seed, inbound=link_faults, outbound=link_faults)
    plan = mission(Flavour.PX4, items).items
    # Two peers of the same configuration and seed, one per client: a transfer one client
    # abandoned must not leave the vehicle busy for the other's next trial.
    with peer_processes(2, faults=faults, heartbeat_period_s=0.2) as ((url, _), (_, mavsdk_url)), \
            Link(url) as link:
        info = wait_vehicle(link, 1, timeout=10.0)
        mavsdk = MavsdkClient(mavsdk_url)
        try:
            ours, theirs, failures = [], [], {}
            for _ in range(trials):
                for results, upload in ((ours, lambda: _ours(link, info, plan, failures)),
                                        (theirs, lambda: mavsdk.upload(plan))):
                    results.append(_timed(upload))
                    if not results[-1][1]:
                        time.sleep(VEHICLE_TRANSFER_TIMEOUT_S)   # let the vehicle drop the transfer
            mavsdk_failures = mavsdk.failures
        finally:
            mavsdk.close()
    ours_s, theirs_s = _median_ok(ours), _median_ok(theirs)
    return {"loss": loss, "latency_ms": latency_s * 1000, "items": items, "trials": trials,
            "ours_median_s": ours_s, "mavsdk_median_s": theirs_s,
            "speedup": round(theirs_s / ours_s, 2) if ours_s and theirs_s else None,
            "ours_success": sum(ok for _, ok in ours) / trials,
            "mavsdk_success": sum(ok for _, ok in theirs) / trials, "ours_failures": failures,
            "mavsdk_failures": mavsdk_failures}


def _median_ok(results: list[tuple[float, bool]]) -> float | None:
    """Median time of the successful uploads (None if none succeeded)."""
    times = [t for t, ok in results if ok]
    return round(statistics.median(times), 4) if times else None


def _at_least_twice_as_fast(row: dict) -> bool:
    """Ours succeeded and took at most half MAVSDK's time (or MAVSDK never succeeded)."""
    if row["ours_median_s"] is None:
        return False
    return row["mavsdk_median_s"] is None or row["speedup"] >= 2


def _ours(link: Link, info, plan, failures: dict) -> bool:
    outcome = transfer(link, Upload(plan, MissionType.MISSION, vehicle=info.address, rtt=link.round_trip(1)))
    if not outcome.result.ok:
        failures[outcome.result.name] = failures.get(outcome.result.name, 0) + 1
    return outcome.result.ok


def bench_fleet(drones: int, items: int, latency_s: float = 0.0) -> dict:
    plan = mission(Flavour.PX4, items)
    faults = FaultScript(inbound=LinkFaults(latency_s=latency_s), outbound=LinkFaults(latency_s=latency_s))
    load = os.getloadavg()[0]

    def run(n: int, name: str) -> dict:
        vehicles_cpu: list[float] = []
        heard: dict[str, float] = {}

        def found(report) -> None:             # its flavour is known once its HEARTBEAT has come
            if report.flavour is not None:
                heard.setdefault(report.drone, time.perf_counter())

        with peer_process(system_id=list(range(1, n + 1)), faults=faults, heartbeat_period_s=FLEET_HEARTBEAT_S,
                          cpu_s=vehicles_cpu) as (url, _):
            targets = [Target(f"d{s}", url, s, plan) for s in range(1, n + 1)]
            start, cpu = time.perf_counter(), time.process_time()
            reports = upload_fleet(targets, on_change=found)
            end, cpu = time.perf_counter(), time.process_time() - cpu
        last_found = max(heard.values(), default=start)
        return {f"{name}_s": round(end - last_found, 4), f"{name}_found_s": round(last_found - start, 4),
                f"{name}_verified": sum(r.ok and bool(r.verified) for r in reports),
                f"{name}_ground_cpu_s": round(cpu, 3),
                f"{name}_vehicles_cpu_s": round(vehicles_cpu[0], 3) if vehicles_cpu else None}

    single, fleet = run(1, "single"), run(drones, "fleet")
    return {"drones": drones, "items": items, "latency_ms": latency_s * 1000, **single, **fleet,
            "ratio": round(fleet["fleet_s"] / single["single_s"], 2), "load_average": round(load, 2)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--items", type=int, default=100, help="items per upload in the loss runs (default 100)")
    parser.add_argument("--trials", type=int, default=11, help="uploads per client and loss level (default 11)")
    parser.add_argument("--drones", type=int, default=50, help="drones in the fleet run (default 50)")
    parser.add_argument("--fleet-items", type=int, default=50, help="items per drone in the fleet run (default 50)")
    parser.add_argument("--losses", type=float, nargs="+", default=list(LOSSES), metavar="LOSS",
                        help="loss levels of the loss runs, the first 0 (default 0 0.1 0.2)")
    args = parser.parse_args(argv)
    for name in ("items", "trials", "drones", "fleet_items"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if args.losses[0] != 0 or not all(0 <= loss < 1 for loss in args.losses):
        parser.error(f"--losses must start at 0 (the reference) and stay in [0, 1), got {args.losses}")
    report: dict = {"benchmark": "upload", "baseline": "MAVSDK MissionRaw (libmavsdk) to the same sitl peer"}
    report["loss"] = []
    for i, loss in enumerate(args.losses):
        row = bench_loss(loss, args.items, args.trials, seed=100 + i)
        report["loss"].append(row)
        print(f"loss {loss:.0%}: {json.dumps(row)}", flush=True)
    report["fleet"] = [bench_fleet(args.drones, args.fleet_items, latency) for latency in (0.0, LATENCY_S)]
    print(f"fleet: {json.dumps(report['fleet'])}", flush=True)
    report["latency"] = bench_loss(0.0, args.items, args.trials, seed=200, latency_s=LATENCY_S)
    print(f"latency: {json.dumps(report['latency'])}", flush=True)
    at0, lossy, slow = report["loss"][0], report["loss"][1:], report["latency"]
    report["goals"] = {
        "no_slower_at_0": at0["speedup"] is not None and at0["speedup"] >= 1,
        "no_slower_at_0_with_latency": slow["speedup"] is not None and slow["speedup"] >= 1,
        "2x_faster_under_loss": all(_at_least_twice_as_fast(r) for r in lossy) if lossy else None,
        "success_at_least_mavsdk": all(r["ours_success"] >= r["mavsdk_success"] for r in report["loss"]),
        "fleet_within_3x": report["fleet"][0]["ratio"] <= 3,
        "fleet_within_3x_with_latency": report["fleet"][1]["ratio"] <= 3,
        "fleet_within_1.2x_with_latency": report["fleet"][1]["ratio"] <= 1.2,
    }
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
