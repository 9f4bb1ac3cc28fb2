"""``zsp plan``: the scenario, the planners, the Pareto search's limits, where to plan, deconfliction."""

from __future__ import annotations


from planner.deconflict.options import STRATEGIES
from planner.flight.options import OBJECTIVES
from planner.search.options import ALGORITHMS, DEFAULT_LABEL_BUDGET, DEFAULT_MAX_PATHS, DEFAULT_TIME_BUDGET
from zsp.argtypes import add_drone_option, dask_address, positive_int, positive_number
from zsp.options import GRAPH_SEARCHES


def register(subparsers) -> None:
    """Add ``zsp plan`` to the ``zsp`` parser."""
    parser = subparsers.add_parser(
        "plan",
        help="plan fuzzy routes for every drone of a scenario",
        description="Plan every drone of a scenario: the GMIR-optimal route (fuzzy Dijkstra), the ranked "
                    "non-dominated routes (Okada-Soper Pareto, with possibility degrees) and the crisp "
                    "baseline (modal values, Bellman-Ford). Exit 1 when some drone cannot be planned.",
        epilog="Example: zsp plan simulation-2 --algorithm pareto --json > plans.json",
    )
    parser.add_argument("scenario", help="a scenario JSON file or the name of a bundled scenario")
    parser.add_argument("--algorithm", choices=(*ALGORITHMS, "all"), default="all",
                        help="which planner to run (default: all)")
    parser.add_argument("--json", action="store_true", help="print the plans as one JSON object")
    parser.add_argument("--all-paths", action="store_true",
                        help="list every path with a non-dominated cost, not one per distinct cost")
    parser.add_argument("--max-paths", type=positive_int, default=DEFAULT_MAX_PATHS, metavar="N",
                        help="stop each drone's Pareto search after N routes; a set cut so is reported as cut "
                             "(default: no limit)")
    parser.add_argument("--label-budget", type=positive_int, default=DEFAULT_LABEL_BUDGET, metavar="N",
                        help="stop a drone's Pareto search after N final labels, with the routes found so far "
                             f"reported as incomplete (default: {DEFAULT_LABEL_BUDGET:,})")
    parser.add_argument("--time-budget", type=positive_number, default=DEFAULT_TIME_BUDGET, metavar="SECONDS",
                        help="stop a drone's Pareto search after SECONDS, likewise (default: "
                             f"{DEFAULT_TIME_BUDGET:g}; a budgeted set depends on the machine's speed)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, default=1, metavar="N",
                       help="plan on N local processes that share the network (default: 1)")
    where.add_argument("--dask", type=dask_address, metavar="ADDRESS",
                       help="plan on the Dask cluster whose scheduler is at ADDRESS (e.g. tcp://10.0.0.5:8786); "
                            "needs the dask extra")
    add_drone_option(parser)
    parser.add_argument("--objective", choices=OBJECTIVES, default=None,
                        help="what Dijkstra minimises: the fuzzy length or the fuzzy energy of the drone's "
                             "aircraft (default: the scenario's flight.objective, else length)")
    parser.add_argument("--deconflict", action="store_true",
                        help="give every drone a route and a departure time clear of all others (strategic "
                             "deconfliction, docs/deconfliction.md); exit 1 when some flight is refused")
    parser.add_argument("--strategy", choices=STRATEGIES, default=None,
                        help="with --deconflict: safe-interval search over the candidate routes (default, sipp) "
                             "or the ground-delay-only baseline; the planning options above plan the candidates")
    parser.add_argument("--graph-search", choices=GRAPH_SEARCHES, default="auto",
                        help="with --deconflict: which flights no candidate fits get the whole-graph search before "
                             "they are refused: auto (default: all of a fleet of up to 255 drones with 5,000 states "
                             "each, above that the classes but the least urgent with 300), all, urgent or off")
    parser.add_argument("--graph-expansions", type=positive_int, default=None, metavar="N",
                        help="with --deconflict: states per whole-graph search (default: as --graph-search says)")
