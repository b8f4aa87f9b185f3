"""The one compiled driver: sampling, zero-order hold, recording, divergence.

A template for :func:`mckibben.sim._specialise.specialise`: the names
between the binding marks are replaced by one plant's pieces and one
controller's law, and numba compiles (and caches) the pair.

Plant pieces (named by the plant's ``KERNELS`` module):

* ``start(pp, ps)``: settle the mode of the initial state;
* ``measure(pp, ps) -> x``: what the sensor reads, m;
* ``advance(pp, ps, u, fe, dt, hsub, fresh, cnt) -> ok``: advance the state
  ``ps`` by ``dt`` (s) under the held command ``u`` and an external force
  ``fe`` (N), with its own event location; ``fresh`` is True on the first
  step after a new command; returns False once the state is not finite.

Controller piece: ``law(cp, cs, x_ref, x, dt) -> u`` (see
:mod:`mckibben.control.base`).

Sensor chain (a float array of layout :data:`mckibben.sim.sensing.SENSOR`,
all zeros for the ideal loop, which then runs exactly as without it): the
controller reads the position through :func:`read_position` (Gaussian noise
from the counter-based generator of :mod:`mckibben.sim._chain`, then the
resolution), and its command reaches the plant ``delay_steps`` output steps
later (a ring of past commands; before that the plant gets the first
command, as if the loop had held the start before t = 0).

References
----------
Tondu 2014, Eq. (3)-(7).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mckibben.sim._chain import gaussian_one
from mckibben.sim.counters import C_DIVERGED_AT
from mckibben.sim.sensing import S_DELAY_STEPS, S_KEY, S_NOISE, S_QUANTUM

# <bindings>
from mckibben.control.integral import integral_law as law
from mckibben.sim._twin import advance, measure, start
# </bindings>


@njit(cache=True, error_model="numpy")
def _fill_nan(rec_p, rec_c, us, k0):
    for j in range(k0, us.shape[0]):
        for i in range(rec_p.shape[1]):
            rec_p[j, i] = np.nan
        for i in range(rec_c.shape[1]):
            rec_c[j, i] = np.nan
        us[j] = np.nan


@njit(cache=True, error_model="numpy")
def _finite(a):
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
    return True


@njit(cache=True, error_model="numpy")
def read_position(pp, ps, sense, k):
    """What the controller reads at output step ``k``: the plant's ``measure`` (m, rad on a joint) plus
    ``noise`` times the counter-based normal draw ``gaussian_one(key, k, 0)`` (none drawn where ``noise`` is
    0), rounded to the nearest multiple of ``quantum`` where it is > 0 (``sense``: layout SENSOR)."""
    x = measure(pp, ps)
    sigma = sense[S_NOISE]
    if sigma > 0.0:
        x += sigma * gaussian_one(np.uint64(sense[S_KEY]), np.uint64(k), np.uint64(0))
    q = sense[S_QUANTUM]
    if q > 0.0:
        x = q * math.floor(x / q + 0.5)
    return x


@njit(cache=True, error_model="numpy")
def drive(pp, ps, cp, cs, ra, fe, dt, per, period, hsub, sense, rec_p, rec_c, us, cnt):
    """Run ``len(ra)`` output steps of ``dt`` (s); the controller samples every ``per`` steps (period s).

    ``pp``/``ps``: plant parameters and state (``ps`` updated); ``cp``/``cs``:
    controller parameters and state (``cs`` updated); ``ra[k]``: the
    reference at the start of step k (m); ``fe[k]``: external force over
    step k (N); ``sense``: the sensor chain (layout SENSOR). At each
    sampling instant (``k % per == 0``) the law reads :func:`read_position`
    and its command is held; with ``D = delay_steps`` the command applied
    over step k is the one held at step ``k - D`` (the first command for
    ``k < D``), so ``advance`` is told ``fresh`` where the applied command
    may have changed (k = 0, or ``k >= D`` and ``(k - D) % per == 0``).
    Records the plant and controller states and the APPLIED command at
    every output sample into ``rec_p``, ``rec_c`` (one row per sample) and
    ``us``; after a non-finite state the rows are NaN and
    ``cnt[diverged_at]`` holds the first such sample.

    References
    ----------
    Tondu 2014, Eq. (7) (the sampled loop).
    """
    n = ra.shape[0]
    for i in range(cnt.shape[0]):
        cnt[i] = 0
    cnt[C_DIVERGED_AT] = -1
    start(pp, ps)
    u = 0.0
    rec_p[0, :] = ps
    rec_c[0, :] = cs
    us[0] = u
    delay = int(sense[S_DELAY_STEPS])
    ring = np.empty(delay + 1)  # ring[k % (D + 1)]: the command held at step k
    held = 0.0
    first = 0.0
    for k in range(n):
        if k % per == 0:
            held = law(cp, cs, ra[k], read_position(pp, ps, sense, k), period)
        if k == 0:
            first = held
        ring[k % (delay + 1)] = held
        if k < delay:
            u = first
            fresh = k == 0
        else:
            u = ring[(k - delay) % (delay + 1)]
            fresh = k == 0 or (k - delay) % per == 0
        ok = advance(pp, ps, u, fe[k], dt, hsub, fresh, cnt)
        if not (ok and _finite(cs)):
            cnt[C_DIVERGED_AT] = k + 1
            _fill_nan(rec_p, rec_c, us, k + 1)
            return
        rec_p[k + 1, :] = ps
        rec_c[k + 1, :] = cs
        us[k + 1] = u
