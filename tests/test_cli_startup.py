"""``zsp --help`` answers at once: the parsers import no planner kernels, plotting, pymavlink or cluster.

Each case runs in a fresh interpreter and lists the modules it imported (no timing here: the
times are measured by bench/cli.py).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from gateway.options import DEFAULT_ITEM_TIMEOUT_S, DEFAULT_REPLY_TIMEOUT_S, DEFAULT_RETRIES, DISCOVERY_TIMEOUT_S
from missions.items import MissionType
from sitl_stubs.options import FLAVOURS
from zsp.cli import COMMANDS, build_parser
from zsp.options import MISSION_FORMATS
from zsp.parsers.clear import TYPES

#: What a command line that only parses must not load (each costs tenths of a second or more).
HEAVY = ("numba", "matplotlib", "scipy", "dask", "distributed", "bluesky", "pymavlink", "networkx", "shapely",
         "pyproj", "osmium", "mavsdk", "numpy")
_LIST_MODULES = """
import json, sys
from zsp.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print(json.dumps(sorted(sys.modules)))
"""
SUBCOMMANDS = [parser.prog.split()[-1] for parser in build_parser()._subparsers._group_actions[0].choices.values()]


def imported(*argv: str) -> list[str]:
    """The modules a fresh interpreter holds after ``zsp ARGV``."""
    done = subprocess.run([sys.executable, "-c", _LIST_MODULES, *argv], capture_output=True, text=True, check=True)
    return json.loads(done.stdout.splitlines()[-1])


def heavy_in(modules: list[str]) -> list[str]:
    return sorted({name.split(".")[0] for name in modules} & set(HEAVY))


def test_every_subcommand_is_listed():
    assert SUBCOMMANDS == [command.__name__.rsplit(".", 1)[-1] for command in COMMANDS]
    assert len(SUBCOMMANDS) == 13


@pytest.mark.parametrize("argv", [("--help",), *((name, "--help") for name in SUBCOMMANDS)], ids=" ".join)
def test_help_imports_nothing_heavy(argv):
    modules = imported(*argv)
    assert heavy_in(modules) == []
    assert not [m for m in modules if m.startswith(("zsp.commands", "planner.search.pareto", "gateway.protocol"))]


def test_scenarios_lists_the_recorded_sizes_without_building_a_network():
    assert heavy_in(imported("scenarios")) == []


def test_a_command_that_plans_loads_the_planner():
    """The check above can fail: running a command imports its work."""
    modules = imported("plan", "simulation-1", "--algorithm", "dijkstra", "--json")
    assert {"numba", "networkx", "zsp.commands.plan"} <= set(modules)


def test_light_choices_match_the_modules_that_use_them():
    from gateway import protocol, waits
    from sitl_stubs.behaviours import PRESETS
    from zsp.jobs import FORMATS

    assert FLAVOURS == tuple(PRESETS)
    assert MISSION_FORMATS == tuple(FORMATS)
    assert {name.upper() for name in TYPES} <= set(MissionType.__members__)
    assert (protocol.Timing().reply, protocol.Timing().item, protocol.Timing().retries) == (
        DEFAULT_REPLY_TIMEOUT_S, DEFAULT_ITEM_TIMEOUT_S, DEFAULT_RETRIES)
    assert waits.DISCOVERY_TIMEOUT_S == DISCOVERY_TIMEOUT_S
