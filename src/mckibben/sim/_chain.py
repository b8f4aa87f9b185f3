"""Compiled pieces of the actuator and sensor chain around a vector row (``sim.vector``).

The pressure command goes through the rig loop's rate limit and clamp, then a
delay of a whole number of periods (a ring of past commands); the position and
the pressures are read with Gaussian noise from a counter-based generator
(splitmix64 then Box-Muller: a pure function of the row's key, its step
counter and a channel, so a row's noise does not depend on the others).

References
----------
Tondu 2014, Section 3.2 (the rig: its converter's range, its encoder).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mckibben.layout import Layout

__all__ = ["CHAIN", "ROW_INTS", "MEASURED", "NOISE", "gaussian_one", "gaussian_many", "issue", "noisy"]

CHAIN = Layout(
    "dt", "rate_step", "p_max", "p_scale", "slot1", "slot2",
    units=("s", "Pa", "Pa", "Pa", "", ""),
)
"""Settings of a chain step: the period ``dt``; the largest change of a command per period ``rate_step``;
the clamp ``p_max``; ``p_scale``, the pressure of the command ``u = 1`` (one-command plants); ``slot1``,
``slot2``: the state slots of the measured pressures (-1: the applied command itself)."""
DT, RATE_STEP, P_MAX, P_SCALE, SLOT1, SLOT2 = CHAIN.indices
ROW_INTS = Layout("k", "latency", units=("", "periods"))
"""Integer slots of a row: its step counter ``k`` and its command delay ``latency`` (periods)."""
K, LATENCY = ROW_INTS.indices
MEASURED = Layout("x", "x_prev", "p1", "p2", units=("m", "m", "Pa", "Pa"))
"""A row's sensor readings: position now and one period before (m, or rad), pressures (Pa; ``p2``: the joint)."""
M_X, M_XPREV, M_P1, M_P2 = MEASURED.indices
NOISE = Layout("position", "pressure", units=("m", "Pa"))
"""A row's sensor noise: standard deviations of the position (m, or rad) and of the pressures (Pa)."""
N_POSITION, N_PRESSURE = NOISE.indices

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_EIGHT = np.uint64(8)


@njit(cache=True, error_model="numpy")
def _mix(z):
    """splitmix64's finaliser (uint64, modulo 2^64)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(cache=True, error_model="numpy")
def gaussian_one(key, counter, channel):
    """A standard normal number, a pure function of the uint64 ``key``, the step ``counter`` and ``channel``."""
    base = key + (np.uint64(counter) * _EIGHT + np.uint64(channel)) * _GOLDEN
    a = _mix(base)
    b = _mix(base ^ _M2)
    u1 = (float(a >> _S11) + 0.5) * 2.0**-53
    u2 = float(b >> _S11) * 2.0**-53
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(cache=True, error_model="numpy")
def gaussian_many(keys, counters, channel, out):
    """:func:`gaussian_one` of every (key, counter) pair into ``out``."""
    for i in range(keys.shape[0]):
        out[i] = gaussian_one(keys[i], counters[i], channel)


@njit(cache=True, error_model="numpy")
def issue(cmd_in, cmd, bad, s):
    """The row's new commands into ``cmd`` (Pa): ``cmd_in`` held within ``cmd +- rate_step``, clamped to
    ``[0, p_max]``; all 0 (vented) if ``bad``."""
    for j in range(cmd.shape[0]):
        c = cmd_in[j]
        if bad:
            c = 0.0
        else:
            c = min(max(c, cmd[j] - s[RATE_STEP]), cmd[j] + s[RATE_STEP])
            c = min(max(c, 0.0), s[P_MAX])
        cmd[j] = c


@njit(cache=True, error_model="numpy")
def noisy(value, sigma, key, counter, channel):
    """``value`` plus ``sigma`` times a standard normal draw (none drawn where ``sigma`` is 0)."""
    if sigma == 0.0:
        return value
    return value + sigma * gaussian_one(key, counter, channel)
