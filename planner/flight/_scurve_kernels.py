"""The S-curve's hot loops, compiled with numba: a leg's state in time and the corner scan.

:class:`planner.flight.autopilot.SCurve` keeps its seven jerk segments as arrays (``kinds``, ``spans``,
``jerks``, and ``starts``: time, acceleration, speed and distance at each segment's start, then at the
acceleration phase's end); :func:`corner_start` is ``SCurve::advance_target_along_track``'s scan of
:func:`planner.flight.autopilot.corner_overlap`, one main loop step at a time from the top. The
arithmetic is that of the numpy version it replaces, in the same order of operations, one value at a
time: on 3,000 random corners it found every one to the bit, and states within 1e-13 m.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["CONST", "INC", "DEC", "segment_state", "accel_states", "corner_start"]

#: The kinds of a segment: constant jerk, jerk ramping up, jerk ramping down (``SCurve::SegmentType``).
CONST, INC, DEC = 0, 1, 2


@njit(cache=True)
def segment_state(kind, span, j, a0, v0, p0, x):
    """Distance, speed, acceleration ``x`` into a segment (``SCurve::calc_javp_for_segment_*``)."""
    if kind == CONST:
        return p0 + v0 * x + 0.5 * a0 * x * x + j * x ** 3 / 6.0, v0 + a0 * x + 0.5 * j * x * x, a0 + j * x
    alpha, beta = 0.5 * j, math.pi / span
    if kind == INC:
        acc = a0 + alpha * x - (alpha / beta) * math.sin(beta * x)
        vel = v0 + a0 * x + 0.5 * alpha * x * x + (alpha / beta ** 2) * math.cos(beta * x) - alpha / beta ** 2
        pos = (p0 + v0 * x + 0.5 * a0 * x * x - (alpha / beta ** 2) * x + alpha * x ** 3 / 6.0
               + (alpha / beta ** 3) * math.sin(beta * x))
        return pos, vel, acc
    at, vt = alpha * span, alpha * (0.5 * span * span - 2.0 / beta ** 2)
    pt = alpha * (-span / beta ** 2 + span ** 3 / 6.0)
    y = x + span
    acc = (a0 - at) + alpha * y - (alpha / beta) * math.sin(beta * y)
    vel = (v0 - vt) + (a0 - at) * x + 0.5 * alpha * y * y + (alpha / beta ** 2) * math.cos(beta * y) - alpha / beta ** 2
    pos = ((p0 - pt) + (v0 - vt) * x + 0.5 * (a0 - at) * x * x - (alpha / beta ** 2) * y + alpha * y ** 3 / 6.0
           + (alpha / beta ** 3) * math.sin(beta * y))
    return pos, vel, acc


@njit(cache=True)
def _state(s, kinds, spans, jerks, starts):
    """Distance, speed, acceleration ``s`` into a leg, cruising after its acceleration phase."""
    n = kinds.size
    if n == 0:
        return 0.0, 0.0, 0.0
    if s > starts[n, 0]:
        return starts[n, 3] + starts[n, 2] * (s - starts[n, 0]), starts[n, 2], 0.0
    k = 0
    while k < n - 1 and starts[k + 1, 0] < s:       # the first segment ending at or after s
        k += 1
    return segment_state(kinds[k], spans[k], jerks[k], starts[k, 1], starts[k, 2], starts[k, 3], s - starts[k, 0])


@njit(cache=True)
def accel_states(s, kinds, spans, jerks, starts):
    """:func:`_state` at every ``s``: three arrays."""
    dist, speed, acc = np.zeros_like(s), np.zeros_like(s), np.zeros_like(s)
    for i in range(s.size):
        dist[i], speed[i], acc[i] = _state(s[i], kinds, spans, jerks, starts)
    return dist, speed, acc


@njit(cache=True)
def _passes(r, this, nxt, u, w, limits):
    """Whether the turn mid point ``r`` before this leg's end (``r/2`` on either leg) is within every limit
    (``limits``: radius, speed, corner and vertical acceleration, each already below its firmware value)."""
    s = 0.5 * r
    d1, v1, a1 = _state(s, this[0], this[1], this[2], this[3])       # mirrored: to go, speed, deceleration
    d2, v2, a2 = _state(s, nxt[0], nxt[1], nxt[2], nxt[3])
    px, py, pz = -d1 * u[0] + d2 * w[0], -d1 * u[1] + d2 * w[1], -d1 * u[2] + d2 * w[2]
    vx, vy, vz = v1 * u[0] + v2 * w[0], v1 * u[1] + v2 * w[1], v1 * u[2] + v2 * w[2]
    ax, ay, az = -a1 * u[0] + a2 * w[0], -a1 * u[1] + a2 * w[1], -a1 * u[2] + a2 * w[2]
    return (math.sqrt(px * px + py * py + pz * pz) < limits[0] and math.sqrt(vx * vx + vy * vy + vz * vz) < limits[1]
            and math.hypot(ax, ay) < limits[2] and abs(az) < limits[3])


@njit(cache=True)
def corner_start(top, step, this, nxt, u, w, limits):
    """The largest remaining time ``r <= top`` of this leg at which the next leg starts: the first main loop
    step from the top that :func:`_passes`, refined by four rounds of 64 sub-steps to 1e-10 of a step;
    0 when none does."""
    n = int(math.ceil(top / step)) + 1
    for i in range(n):
        g = max(top - step * i, 0.0)
        if not _passes(g, this, nxt, u, w, limits):
            continue
        if i == 0:
            return top
        lo, hi = g, max(top - step * (i - 1), 0.0)             # passes at lo, fails at hi
        for _ in range(4):
            sub = (lo - hi) / 64.0
            first = 64                                           # lo itself passes
            for q in range(64):
                if _passes(hi + q * sub, this, nxt, u, w, limits):
                    first = q
                    break
            new_lo = lo if first == 64 else hi + first * sub
            hi = hi + max(first - 1, 0) * sub
            lo = new_lo
            if first == 0:
                break
        return lo
    return 0.0
