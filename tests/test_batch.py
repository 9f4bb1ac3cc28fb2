"""Batch planning: the same plans serially, on a forked process pool and on a Dask LocalCluster."""

import dataclasses
import gc
import multiprocessing
import pickle
import re
import socket
import sys
import threading

import numpy as np
import pytest

import planner.batch
from planner.search.arrays import arc_arrays
from planner.batch import peak_rss_mb, run_tasks
from planner.errors import PlannerError
from planner.flight.model import Wind
from planner.fuzzy import Triangular
from planner.airspace.network import AirwayNetwork
from planner.planning import plan, plan_batch
from planner.scenario import Drone
from zsp.scenario import load_scenario


@pytest.fixture(scope="module")
def city():
    """The bundled city (2,031 airway nodes) with 60 drones: 12 origins, shared pairs, one failure."""
    scenario = load_scenario("city").airspace
    grounds = sorted({node[1] for node in scenario.network.graph if node[0] == scenario.drones[0].layer})
    rng = np.random.default_rng(7)
    origins = rng.choice(len(grounds), size=12, replace=False).tolist()
    drones = []
    for i in range(60):
        origin = grounds[origins[i % 12]]
        destination = grounds[int(rng.integers(len(grounds)))] if i % 5 else grounds[origins[(i + 1) % 12]]
        drones.append(Drone(f"d{i}", origin, destination, scenario.drones[0].layer))
    drones.append(Drone("lost", grounds[0], "no-such-node", scenario.drones[0].layer))
    return dataclasses.replace(scenario, drones=tuple(drones))


OPTIONS = {"time_budget": None}                  # a time budget depends on the machine, the others do not


def test_a_process_pool_plans_exactly_what_the_serial_run_plans(city):
    serial = plan(city, **OPTIONS)
    seen = []
    pooled = plan_batch(city, workers=2, progress=lambda done, total: seen.append((done, total)), **OPTIONS)
    assert pooled.plans == serial
    assert [p.drone.id for p in pooled.plans] == [d.id for d in city.drones]
    assert pooled.plans[-1].error == "destination node 'no-such-node' not in network"
    assert seen and seen[-1][0] == seen[-1][1] and [d for d, _ in seen] == sorted(d for d, _ in seen)
    workers = [name for name in pooled.peak_rss_mb if name.startswith("pid ")]
    assert 1 <= len(workers) <= 2 and "main" in pooled.peak_rss_mb
    assert all(mb > 10 for mb in pooled.peak_rss_mb.values())


def test_a_dask_cluster_plans_exactly_what_the_serial_run_plans(city):
    distributed = pytest.importorskip("distributed")
    serial = plan(city, **OPTIONS)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            on_cluster = plan_batch(city, dask=client, **OPTIONS)
            by_address = plan(city, dask=cluster.scheduler_address, algorithms=["dijkstra"], **OPTIONS)
    assert on_cluster.plans == serial
    assert [p.dijkstra for p in by_address] == [p.dijkstra for p in serial]


def test_a_dask_cluster_plans_energy_routes_and_ways_back_on_arrays_alone(city):
    """The workers get the network without its graph: every table the energy trees (two aircraft,
    winds with a direction, so street geometry) and the ways back need is built before it is sent."""
    distributed = pytest.importorskip("distributed")
    winds = {"low": Wind(Triangular(3.0, 1.0, 2.0), Triangular(90.0, 20.0, 20.0)), "high": Wind(Triangular(6.0, 2.0, 2.0))}
    drones = tuple(dataclasses.replace(d, aircraft="m210") if i % 3 else d for i, d in enumerate(city.drones))
    windy = dataclasses.replace(city, network=load_scenario("city").airspace.network, drones=drones, winds=winds)
    options = {**OPTIONS, "objective": "energy", "returns": True, "algorithms": ["dijkstra", "crisp"]}
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            on_cluster = plan(windy, dask=client, **options)         # first: nothing derived before
    serial = plan(dataclasses.replace(windy, network=load_scenario("city").airspace.network), **options)
    assert on_cluster == serial
    assert {p.dijkstra.kind for p in serial if not p.error} == {"dijkstra"} and sum(p.back is not None for p in serial) > 40


def test_a_network_without_its_graph_refuses_the_graph_and_pickles_no_fuzzy_objects(city):
    with city.network.noting_derived() as needed:
        plan(city, **OPTIONS)                            # builds the arrays, and their cost objects once asked for
    assert ("arc_arrays", "cost") in needed and ("pareto", "cost") in needed
    assert len(arc_arrays(city.network).costs) == len(arc_arrays(city.network).tails)
    lean = pickle.loads(pickle.dumps(city.network.without_graph(needed)))
    assert repr(lean) == repr(city.network) and set(lean._derived) == needed
    for ask in (lambda g: g.nodes, lambda g: ("low", 1) in g, len, iter):
        with pytest.raises(PlannerError, match="sent without its graph"):
            ask(lean.graph)
    assert "costs" not in vars(arc_arrays(lean))         # 400k objects on Delaware: not pickled
    assert arc_arrays(lean).costs == arc_arrays(city.network).costs       # but remade from the numbers


def test_the_next_batch_on_a_client_reuses_the_network_its_workers_hold(city, monkeypatch):
    distributed = pytest.importorskip("distributed")
    scattered = []
    real = distributed.Client.scatter
    monkeypatch.setattr(distributed.Client, "scatter", lambda self, data, **kw: (scattered.append(len(data)),
                                                                                 real(self, data, **kw))[1])
    serial = plan(city, **OPTIONS)
    anew = dataclasses.replace(city, network=load_scenario("city").airspace.network)   # nothing derived yet
    other = dataclasses.replace(city, network=_with_arc_closed(city.network, serial[0].dijkstra.arcs[1]))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            batches = [plan_batch(scenario, dask=client, **OPTIONS).plans for scenario in (anew, anew, city, other, city)]
            by_address = plan_batch(city, dask=cluster.scheduler_address, **OPTIONS).plans
    assert batches[3] == plan(other, **OPTIONS) != serial
    assert all(plans == serial for plans in batches[:3] + [batches[4], by_address])
    assert len(scattered) == 4          # anew; not again (what it derived since is not sent), nor city's same bytes;
                                        # then other, city, by address
    assert planner.batch._SCATTERED is None              # a client of its own is closed with its network's bytes


def test_a_batch_with_nothing_to_plan_sends_nothing(city, monkeypatch):
    distributed = pytest.importorskip("distributed")
    scattered = []
    monkeypatch.setattr(distributed.Client, "scatter", lambda self, data, **kw: scattered.append(data))
    lost = dataclasses.replace(city, drones=(city.drones[-1],))     # its destination is not in the network
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            [only] = plan(lost, dask=client, **OPTIONS)
    assert only.error == "destination node 'no-such-node' not in network" and scattered == []


def _with_arc_closed(network: AirwayNetwork, arc: tuple) -> AirwayNetwork:
    graph = network.graph.copy()
    graph.edges[arc]["closed"] = True
    return AirwayNetwork(graph, network.layers, network.altitude_reference, network.volumes)


def test_a_pickled_network_takes_its_arrays_along_and_plans_the_same(city):
    serial = plan(city, **OPTIONS)                   # builds and keeps the arrays on the network
    copy = pickle.loads(pickle.dumps(city.network))
    assert set(copy._derived) == set(city.network._derived)
    assert plan(dataclasses.replace(city, network=copy), **OPTIONS) == serial


def test_budgets_reach_every_drone_of_a_batch(city):
    plans = plan(city, algorithms=["pareto"], label_budget=3, time_budget=None)
    cut = [p for p in plans if p.pareto_stopped_by]
    assert cut and all(p.pareto_stopped_by == "label_budget" and p.pareto_limit == 3 for p in cut)
    assert all(p.notes and "label budget" in p.notes[0] for p in cut)


def test_bad_batch_options_are_refused(city, monkeypatch):
    with pytest.raises(PlannerError, match="workers must be >= 1"):
        run_tasks(city.network, [len], workers=0)
    pytest.importorskip("distributed")
    monkeypatch.setattr("planner.batch.DASK_CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(PlannerError, match="--dask tcp://127.0.0.1:1: cannot reach a Dask scheduler"):
        run_tasks(city.network, [len], dask="tcp://127.0.0.1:1")


@pytest.mark.parametrize("answer, message", [
    (None, "no Dask scheduler answered within 1.25 s (something accepts connections there and says nothing)"),
    (b"\x00\x01garbage" * 100, "what answered is not a Dask scheduler"),
    (b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n", "what answered is not a Dask scheduler"),
])
def test_a_server_that_is_no_dask_scheduler_is_named_in_bounded_time(city, monkeypatch, answer, message):
    pytest.importorskip("distributed")
    monkeypatch.setattr("planner.batch.DASK_CONNECT_TIMEOUT_S", 1.0)
    with socket.create_server(("127.0.0.1", 0)) as server:
        accepted = []

        def serve():
            connection, _ = server.accept()
            accepted.append(connection)
            if answer is not None:
                connection.sendall(answer)

        threading.Thread(target=serve, daemon=True).start()
        address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
        with pytest.raises(PlannerError, match=re.escape(f"--dask {address}: {message}")):
            run_tasks(city.network, [len], dask=address)
        for connection in accepted:
            connection.close()


def test_a_dask_worker_is_named_as_no_scheduler_and_the_probes_leave_no_client_behind(city):
    """A worker answers the identity question as a worker: refused by what it says. None of the refused probes
    (this one, or the fake servers' above) leaves a half-made Client whose collection could take distributed's
    LoopRunner lock later: a cluster and a batch on it still start afterwards."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        [worker] = cluster.scheduler_info["workers"]
        before = _clients(distributed)
        with pytest.raises(PlannerError, match=re.escape(f"--dask {worker}: what answered is not a Dask scheduler "
                                                         "(it says it is 'Worker')")):
            run_tasks(city.network, [len], dask=worker)
        assert _clients(distributed) <= before                 # none made (an older one may have gone)
        two = dataclasses.replace(city, drones=city.drones[:2])
        assert plan_batch(two, dask=cluster.scheduler_address, **OPTIONS).plans == plan(two, **OPTIONS)


def _clients(distributed) -> set[int]:
    """The ids of the Client objects alive after a full collection."""
    gc.collect()
    return {id(o) for o in gc.get_objects() if isinstance(o, distributed.Client)}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux counts a spawned process's own memory")
def test_a_spawned_process_reports_its_own_peak_memory_not_its_parents():
    held = np.ones(40_000_000)                           # 320 MB touched here, before the spawn
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        child = pool.apply(peak_rss_mb)
    assert peak_rss_mb() > held.nbytes / 2**20 > child + 200
