"""Frozen reference flights of planner.flight.px4: drawn missions and what the model flew for them.

``tests/data/px4_reference.json`` was written by ``python tests/_px4_reference.py`` from the pure-Python
model (main at f8f46cd, before the loop was compiled), so tests/test_px4_kernel.py checks the compiled
model against values no code in the repository computes any more. The draw covers what the loop
branches on: takeoff heights below and above ``NAV_MC_ALT_RAD`` and ``MPC_LAND_ALT1``, a first waypoint
above, below or at the takeoff altitude, airways of 0.5-400 m turning 0-180 degrees, columns up and down,
repeated points, holds, per-point acceptance radii, per-leg speeds (some above ``MPC_XY_VEL_MAX``), a
landing point off the last waypoint, a vehicle armed long ago or just now, and non-default parameters.
Re-running it re-draws the same missions (seeded) and re-flies them with whatever model is installed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

REFERENCE = Path(__file__).parent / "data" / "px4_reference.json"
#: How many missions are drawn, and the seed they are drawn with.
CASES, SEED = 160, 20261224
#: Parameter sets the draws pick from (besides PX4's defaults, picked half the time).
OVERRIDES = ({"MPC_TKO_RAMP_T": 0.0}, {"MPC_LAND_ALT1": 3.0}, {"NAV_ACC_RAD": 2.0}, {"EKF2_PREDICT_US": 4000.0},
             {"MPC_JERK_AUTO": 8.0, "MPC_ACC_HOR": 5.0}, {"MPC_XY_CRUISE": 8.0, "MPC_Z_V_AUTO_UP": 5.0},
             {"COM_SPOOLUP_TIME": 0.0, "LNDMC_TRIG_TIME": 0.0, "MPC_LAND_ALT2": 0.0, "MPC_LAND_ALT1": 0.0})


def draw(rng: np.random.Generator) -> dict:
    """One mission: ``fly_path``'s arguments as JSON (``None`` for an unset radius, speed or ``armed_s``)."""
    ground = float(rng.uniform(-3.0, 3.0))
    top = ground + float(rng.choice([0.5, 2.0, 6.0, 12.0, 30.0, 80.0]))
    points = [[0.0, 0.0, ground], [0.0, 0.0, top]]
    x = y = heading = 0.0
    z = top + float(rng.choice([0.0, 0.0, 5.0, -0.4, 20.0]))
    if rng.random() < 0.3:
        x, y = (float(c) for c in rng.uniform(-40, 40, 2))
    points.append([x, y, z])
    for _ in range(int(rng.integers(0, 7))):
        kind = rng.random()
        if kind < 0.15:                                            # a column up or down
            z = max(z + float(rng.choice([-25.0, -10.0, 10.0, 30.0])), ground + 1.0)
        elif kind < 0.22:                                          # the same point again
            pass
        else:                                                      # an airway, maybe climbing a little
            heading += math.radians(float(rng.choice([0.0, 30.0, 90.0, 150.0, 180.0, rng.uniform(-180, 180)])))
            length = float(np.exp(rng.uniform(math.log(0.5), math.log(400.0))))
            x, y = x + length * math.cos(heading), y + length * math.sin(heading)
            if rng.random() < 0.2:
                z += float(rng.uniform(-3.0, 3.0))
        points.append([x, y, z])
    offset = rng.uniform(-4, 4, 2) if rng.random() < 0.25 else np.zeros(2)
    points.append([x + float(offset[0]), y + float(offset[1]), min(ground + float(rng.uniform(-1, 1)), z - 1.0)])
    n = len(points)
    speeds = None if rng.random() < 0.3 else [None if rng.random() < 0.2 else float(rng.uniform(1.0, 15.0))
                                              for _ in range(n - 1)]
    holds = [float(rng.choice([0.0, 0.0, 0.0, 0.5, 3.0, 30.0])) if 2 <= k < n - 1 else 0.0 for k in range(n)]
    radii = None if rng.random() < 0.4 else [None if rng.random() < 0.3 else float(rng.choice([0.5, 2.0, 10.0, 25.0]))
                                             for _ in range(n)]
    armed = [None, 0.0, 0.4, 5.0][int(rng.integers(0, 4))]
    params = {} if rng.random() < 0.5 else OVERRIDES[int(rng.integers(0, len(OVERRIDES)))]
    return {"points": points, "speeds": speeds, "holds": holds, "radii": radii, "armed_s": armed, "params": params}


def fly(case: dict):
    """``case`` flown by the installed model."""
    from planner.flight.px4 import PX4_DEFAULTS, Px4Parameters, fly_path

    params = Px4Parameters.from_parameters(case["params"], base=PX4_DEFAULTS) if case["params"] else PX4_DEFAULTS
    return fly_path(case["points"], case["speeds"], params=params, holds_s=case["holds"],
                    armed_s=math.inf if case["armed_s"] is None else case["armed_s"], radii_m=case["radii"])


def sample_times(flight) -> list[float]:
    """When the track is sampled: at and just before every reach, at the phases' edges and at 10 times between."""
    around = [t + d for t in flight.reached_s for d in (-0.05, 0.0)]
    edges = [flight.liftoff_s, flight.takeoff_s, flight.descent_start_s, flight.touchdown_s]
    return sorted({*around, *edges, *np.linspace(-1.0, flight.disarmed_s + 1.0, 10).tolist()})


def outcome(flight) -> dict:
    """What a flight is checked by: its times, and its track (position, velocity, heading) at the sample times."""
    times = sample_times(flight)
    track = [[*flight.track.at(t)[0].tolist(), *flight.track.at(t)[1].tolist(), flight.track.at(t)[2]] for t in times]
    return {"reached_s": list(flight.reached_s), "leg_s": list(flight.leg_s), "liftoff_s": flight.liftoff_s,
            "takeoff_s": flight.takeoff_s, "descent_start_s": flight.descent_start_s,
            "touchdown_s": flight.touchdown_s, "landed_s": flight.landed_s, "disarmed_s": flight.disarmed_s,
            "track_t": times, "track": track}


def main() -> None:
    rng = np.random.default_rng(SEED)
    cases = [draw(rng) for _ in range(CASES)]
    REFERENCE.write_text(json.dumps([{**case, "flown": outcome(fly(case))} for case in cases]) + "\n")


if __name__ == "__main__":
    main()
