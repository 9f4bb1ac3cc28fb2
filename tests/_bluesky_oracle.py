"""Fly a BlueSky scenario headless (``bluesky.init(mode='sim', detached=True)``) and report its losses of separation.

BlueSky runs in a child process (it keeps global state and installs signal handlers), with its work
folder (settings, navigation cache: about a minute to build the first time) under the zsp cache
folder, ``$ZSP_CACHE_DIR`` or ``~/.cache/zsp-gateway``. It fast-forwards the scenario, stepping the
simulation (0.2 s steps, conflict detection at every step) until ``until_s``, and prints the unique pairs
that lost separation (``traf.cd.lospairs_all``) and where each aircraft was last before it was deleted.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

_SCRIPT = r"""
import json, sys, contextlib, io
scn, until, workdir = sys.argv[1], float(sys.argv[2]), sys.argv[3]
with contextlib.redirect_stdout(io.StringIO()):
    import bluesky as bs
    bs.init(mode='sim', detached=True, workdir=workdir)
    bs.stack.stack(f'IC {scn}')
    bs.stack.stack('DT 0.2')
    last = {}
    bs.sim.step()
    bs.traf.asastimer.setdt(0.2)            # detect at every step, not BlueSky's default 1 s
    while bs.sim.simt < until:
        bs.sim.step()
        last.update(zip(bs.traf.id, zip(bs.traf.lat.tolist(), bs.traf.lon.tolist())))
pairs = sorted(sorted(pair) for pair in bs.traf.cd.lospairs_all)
print(json.dumps({"los_pairs": pairs, "aircraft": len(last), "last": last, "simt": bs.sim.simt}))
"""


def cache_dir() -> Path:
    base = os.environ.get("ZSP_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "zsp-gateway")
    path = Path(base) / "bluesky"
    path.mkdir(parents=True, exist_ok=True)
    return path


def fly(scn: Path, until_s: float, timeout_s: float = 900.0) -> dict:
    """Fly ``scn`` until ``until_s`` simulated seconds; ``{"los_pairs", "aircraft", "last", "simt"}``
    (``last``: each aircraft's last ``[lat, lon]``)."""
    done = subprocess.run([sys.executable, "-c", _SCRIPT, str(scn), str(until_s), str(cache_dir())],
                          capture_output=True, text=True, timeout=timeout_s, cwd=cache_dir())
    if done.returncode != 0:
        raise RuntimeError(f"bluesky failed ({done.returncode}): {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])
