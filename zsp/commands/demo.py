"""``zsp demo``: the whole job in one command (see :mod:`zsp.demo`)."""

from __future__ import annotations

import argparse

from zsp.demo import run_demo


def run(args: argparse.Namespace) -> int:
    return run_demo(args.scenario, out=args.out, loss=args.loss, drones=args.drones, demand=args.demand,
                    verbose=args.verbose, speedup=args.speedup, live_map=args.live_map)
