"""bench/scale.py: its DIMACS reader, the layered Delaware model and the whole run, on small graphs of the same format."""

import json

import pytest

from _planner_oracles import bench_module

GRAPH = """c a 9th DIMACS challenge graph
p sp 4 5
a 1 2 760
a 2 1 760
a 2 3 10
a 3 4 0
a 4 1 33
"""


def test_read_dimacs(tmp_path):
    path = tmp_path / "tiny.gr"
    path.write_text(GRAPH)
    ground = bench_module("scale").read_dimacs(path)
    assert sorted(ground.nodes) == [1, 2, 3, 4]
    assert sorted((u, v, d["length_m"]) for u, v, d in ground.edges(data=True)) == [
        (1, 2, 760.0), (2, 1, 760.0), (2, 3, 10.0), (3, 4, 0.0), (4, 1, 33.0)]


def test_delaware_model_has_three_layers_and_connectors_at_every_fourth_node(tmp_path):
    path = tmp_path / "tiny.gr"
    path.write_text(GRAPH)
    _, network = bench_module("scale").delaware(path)
    assert network.graph.number_of_nodes() == 12
    connectors = [(u, v) for u, v, d in network.graph.edges(data=True) if d["kind"] == "connector"]
    assert sorted(connectors) == sorted([(("L1", 4), ("L2", 4)), (("L2", 4), ("L1", 4)),
                                         (("L2", 4), ("L3", 4)), (("L3", 4), ("L2", 4))])


def test_counts_below_one_are_refused_by_name(capsys):
    with pytest.raises(SystemExit) as stop:
        bench_module("scale").main(["--rounds", "0"])
    assert stop.value.code == 2 and "--rounds must be at least 1, got 0" in capsys.readouterr().err


def grid_dimacs(k: int) -> str:
    """A DIMACS graph of a k x k street grid, streets both ways, 100 to 149 m a block."""
    arcs = []
    for row in range(k):
        for col in range(k):
            node = row * k + col + 1
            if col + 1 < k:
                arcs += [(node, node + 1), (node + 1, node)]
            if row + 1 < k:
                arcs += [(node, node + k), (node + k, node)]
    lines = ["c a k x k grid", f"p sp {k * k} {len(arcs)}"]
    lines += [f"a {u} {v} {100 + (i * 37) % 50}" for i, (u, v) in enumerate(arcs)]
    return "\n".join(lines) + "\n"


def test_scale_bench_runs_on_a_tiny_graph_and_its_batches_agree(tmp_path, capsys):
    """The whole benchmark, every part, on an 8 x 8 grid (the Delaware graph is not needed)."""
    path = tmp_path / "grid.gr"
    path.write_text(grid_dimacs(8))
    code = bench_module("scale").main(["--dimacs", str(path), "--pairs", "3", "--trees", "3", "--drones", "10",
                                       "--origins", "3", "--workers", "2", "--rounds", "1",
                                       "--ceiling-loop", "1000"])
    report = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert code == 0
    assert set(report) == {"benchmark", "network", "pareto_delaware", "dijkstra_trees", "batch_delaware"}
    assert report["network"]["file"] == "grid.gr"
    # 64 intersections and 224 arcs on three layers, connectors both ways at nodes 4, 8, ..., 64
    assert report["network"]["nodes"] == 3 * 64 and report["network"]["arcs"] == 3 * 224 + 16 * 2 * 2
    pareto = report["pareto_delaware"]
    assert pareto["pairs"] == 3 == len(pareto["set_sizes"]) == sum(pareto["outcomes"].values())
    assert min(pareto["set_sizes"]) >= 1                 # the grid is connected: every pair has a route
    assert report["dijkstra_trees"]["trees"] == 3
    batch = report["batch_delaware"]
    assert (batch["drones"], batch["origins"], batch["workers"], batch["rounds"]) == (10, 3, 2, 1)
    assert batch["pool_identical"] is True and batch["dask_identical"] is True
    assert 0 <= batch["within_battery"] <= batch["routed"] <= batch["drones"]
    assert all(len(values) == 1 for values in batch["per_round"].values())
    assert batch["machine_ceiling"] > 0


@pytest.mark.parametrize("argv, message", [
    (["--trees", "1"], "--trees must be at least 2"),
    (["--origins", "65"], "--origins must be at most the graph's 64 intersections, got 65"),
    (["--parts", "dijkstra_trees", "--trees", "65"], "--trees must be at most the graph's 64 intersections, got 65"),
])
def test_counts_the_graph_cannot_give_are_refused_by_name(argv, message, tmp_path, capsys):
    path = tmp_path / "grid.gr"
    path.write_text(grid_dimacs(8))
    with pytest.raises(SystemExit) as stop:
        bench_module("scale").main(["--dimacs", str(path), *argv])
    assert stop.value.code == 2 and message in capsys.readouterr().err

