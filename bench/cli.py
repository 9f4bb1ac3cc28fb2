"""How fast the ``zsp`` command line answers: ``--help``, every ``SUBCOMMAND --help``, ``zsp scenarios``.

Each case runs in a fresh interpreter, as the console script does (``from zsp.cli import main``),
``--repeats`` times (default 5); the median wall time is reported. Baselines in the same run: the
interpreter starting and stopping (``python -c pass``), and importing every command's work module
(``zsp.commands.*``: what each ``zsp`` call imported before the parsers were split from the work).
Targets: ``--help`` and every subcommand's ``--help`` at most 0.25 s, ``zsp scenarios`` at most
0.5 s. The last line is one JSON object; exit 0 when every target is met.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from zsp.cli import COMMANDS  # noqa: E402

HELP_TARGET_S = 0.25
SCENARIOS_TARGET_S = 0.5
_ZSP = "import sys; from zsp.cli import main; sys.exit(main())"


def median_wall_s(code: str, argv: list[str], repeats: int) -> float:
    """Median wall time of ``python -c CODE ARGV`` in a fresh interpreter (stdout discarded); a run
    that fails stops the benchmark with its error (a crash is no fast answer)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", code, *argv], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True, check=False)
        times.append(time.perf_counter() - start)
        if done.returncode != 0:
            raise SystemExit(f"bench/cli.py: {' '.join(argv) or code!r} exited {done.returncode}: {done.stderr.strip()}")
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs per case; the median counts (default 5)")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")
    names = [command.__name__.rsplit(".", 1)[-1] for command in COMMANDS]
    interpreter_s = median_wall_s("pass", [], args.repeats)
    eager_s = median_wall_s("; ".join(f"import zsp.commands.{name}" for name in names), [], args.repeats)
    help_s = {"zsp --help": median_wall_s(_ZSP, ["--help"], args.repeats)}
    help_s.update({f"zsp {name} --help": median_wall_s(_ZSP, [name, "--help"], args.repeats) for name in names})
    scenarios_s = median_wall_s(_ZSP, ["scenarios"], args.repeats)
    slowest = max(help_s, key=help_s.get)
    report = {
        "benchmark": "cli", "repeats": args.repeats,
        "baseline_interpreter_s": round(interpreter_s, 3), "baseline_eager_imports_s": round(eager_s, 3),
        "help_s": {case: round(seconds, 3) for case, seconds in help_s.items()},
        "slowest_help": slowest, "slowest_help_s": round(help_s[slowest], 3),
        "slowest_help_over_eager": round(help_s[slowest] / eager_s, 3),
        "scenarios_s": round(scenarios_s, 3), "scenarios_over_eager": round(scenarios_s / eager_s, 3),
        "help_target_s": HELP_TARGET_S, "scenarios_target_s": SCENARIOS_TARGET_S,
        "met": help_s[slowest] <= HELP_TARGET_S and scenarios_s <= SCENARIOS_TARGET_S,
        "load_average_1": round(os.getloadavg()[0], 2),
    }
    print(json.dumps(report))
    return 0 if report["met"] else 1


if __name__ == "__main__":
    sys.exit(main())
