"""bench/scale.py's DIMACS reader and the layered Delaware model, on a small graph of the same format."""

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
