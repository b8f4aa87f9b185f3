"""A linear black-box baseline: a third-order transfer function with dead time from the pressures to the output.

``mckibben validate`` sets the calibrated physical model's errors beside
those of this model, fitted by the same command on the same fit logs, so
that the user sees what the physics buys over a black box::

    y(s) = sum_j B_j(s) / A(s) e^{-s tau} u_j(s) + y_offset,
    A(s) = s^3 + a1 s^2 + a2 s + a3,    B_j(s) = b_j2 s^2 + b_j1 s + b_j0.

Rest at the first sample
    Every simulation -- each fit log's, and :meth:`LinearBaseline.simulate`'s
    -- starts *at rest* at its first sample: the inputs have held their first
    value for ever (so the delayed inputs too), the model's state is the
    equilibrium of those inputs and the output is its first measured value
    (``y0``). The model then answers the inputs' changes from their first
    value: ``y(t) = y0 + sum_j G_j (u_j - u_j(t0))``. Where no ``y0`` is
    given the output starts at the model's own equilibrium,
    ``y_offset + sum_j G_j(0) (u_j(t0) - u_j_offset)``.

Inputs between samples
    The inputs are held from one sample to the next (zero-order hold), as a
    controller's commands are; the simulation is exact for such inputs, on a
    uniform or a non-uniform time grid (the delayed inputs change between
    samples when the steps are uneven: each piece is integrated exactly).

The fit (:func:`fit_baseline`)
    Output-error least squares: the sum over every sample of every fit log of
    (simulated - measured output)^2, each log simulated from rest at its
    first sample. The logs are resampled onto one uniform grid (their median
    step; inputs held, output interpolated). The denominator is
    ``A(s) = (s + r)(s^2 + c1 s + c2)`` with ``r, c1, c2 > 0`` as
    log-parameters: every stable cubic is of that form, and no step of the
    search leaves that set. The output is linear in the numerators, which are
    solved for at each denominator (variable projection), so
    :func:`scipy.optimize.least_squares` searches the three denominator
    parameters only. It starts from an equation-error (ARX) estimate of the
    discretised model, a linear least-squares problem, whose poles are mapped
    back to continuous time and into the stable set. The dead time is a
    whole number of samples from a grid (0 to :data:`MAX_DELAY_S`): each one
    is scored by its output-error cost and the best is kept (the denominator
    and the delay are refined in turn until the delay stays put).

References
----------
Ljung, System Identification: Theory for the User (1999), Sections 4.2 and 7.3 (output-error models,
prediction-error fit) and 10.1 (separable least squares); the LAAS-CNRS identification of the elbow's logs
(``shared/data/laas-elbow/README.md``: about 207.1 / (s^3 + 10.73 s^2 + 84.23 s + 366), dP -> theta).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter, ss2tf

from .._validate import validate_finite, validate_nonnegative
from ..errors import DataError, ParameterError

__all__ = ["BaselineData", "LinearBaseline", "fit_baseline", "rms_errors", "MAX_DELAY_S", "MIN_SAMPLES",
           "ORDER"]

ORDER = 3
"""Order of the denominator A(s) (and of the model's state)."""
MAX_DELAY_S = 0.3
"""Largest dead time of the default delay grid, s."""
COARSE_STEP_S = 0.05
"""Step of the coarse grid the fit starts on, s (:func:`_coarse_start`)."""
MIN_SAMPLES = 10
"""Fewest samples a fit log may have."""
_KEYS = ("den", "num", "delay_s", "input_offsets", "output_offset", "input_names", "output_name")
_UNIFORM_RTOL = 1e-6
"""Steps equal within this fraction of their mean: a uniform grid (the fast, filtered path)."""
_TAYLOR_TERMS = 18
"""Terms of the matrix exponential's series (:func:`_expm`)."""
_TOL = 1e-6
"""Relative change of the cost and of the parameters that ends a search (``ftol``, ``xtol``)."""
_MAX_ITER = 4
"""Most rounds of (refine the denominator, rescan the delay) in the fit."""


class BaselineData(NamedTuple):
    """One log as the baseline reads it.

    Attributes
    ----------
    t : array (n,)
        Time, s, strictly increasing.
    inputs : array (n, m)
        The inputs in SI (e.g. the two pressures, Pa).
    output : array (n,)
        The measured output in SI (rad or m).
    name : str
        The log's name (used in messages and in :func:`rms_errors`).
    """

    t: np.ndarray
    inputs: np.ndarray
    output: np.ndarray
    name: str = "log"


# -- validation --------------------------------------------------------------------------------------------------

def _time(name: str, t, least: int = 1) -> np.ndarray:
    """``t`` as a finite, strictly increasing 1-D float array of at least ``least`` samples, s."""
    try:
        v = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"`{name}` must be a 1-D array of times in s; got {type(t).__name__}") from None
    if v.ndim != 1 or v.size < least:
        raise DataError(f"`{name}` must be a 1-D array of at least {least} times in s; got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise DataError(f"`{name}` must be finite; got {int(np.sum(~np.isfinite(v)))} non-finite values")
    if np.any(np.diff(v) <= 0.0):
        k = int(np.flatnonzero(np.diff(v) <= 0.0)[0])
        raise DataError(f"`{name}` must increase strictly, s; got {v[k]:g} then {v[k + 1]:g} at index {k}")
    return v


def _matrix(name: str, value, n: int, m: int) -> np.ndarray:
    """``value`` as a finite ``(n, m)`` float array (a 1-D array of ``n`` when ``m == 1``)."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"`{name}` must be an array of numbers; got {type(value).__name__}") from None
    if v.ndim == 1 and m == 1:
        v = v[:, None]
    if v.shape != (n, m):
        raise DataError(f"`{name}` must have shape ({n}, {m}) (samples, inputs); got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise DataError(f"`{name}` must be finite; got {int(np.sum(~np.isfinite(v)))} non-finite values")
    return v


def _vector(name: str, value, n: int) -> np.ndarray:
    """``value`` as a finite 1-D float array of ``n``."""
    return _matrix(name, value, n, 1)[:, 0]


def _floats(name: str, value, n: int) -> tuple[float, ...]:
    """``value`` as a tuple of ``n`` finite floats, else :class:`ParameterError` naming ``name``."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != n:
        raise ParameterError(f"`{name}` must be a list of {n} numbers; got {value!r}")
    return tuple(validate_finite(f"{name}[{i}]", x) for i, x in enumerate(value))


def _names(name: str, value) -> tuple[str, ...]:
    """A non-empty tuple of distinct non-empty strings."""
    if isinstance(value, str) or not hasattr(value, "__len__") or len(value) == 0 \
            or not all(isinstance(s, str) and s for s in value) or len(set(value)) != len(value):
        raise ParameterError(f"`{name}` must be a non-empty list of distinct non-empty strings; got {value!r}")
    return tuple(value)


def _check_den(den: tuple[float, float, float]) -> None:
    """Refuse an unstable or marginal A(s) (Routh-Hurwitz for a cubic: a1, a3 > 0 and a1 a2 > a3)."""
    a1, a2, a3 = den
    if not (a1 > 0.0 and a3 > 0.0 and a1 * a2 > a3):
        raise ParameterError(f"`den` must be a stable s^3 + a1 s^2 + a2 s + a3 (a1, a3 > 0 and a1 a2 > a3); "
                             f"got a1={a1:g}, a2={a2:g}, a3={a3:g}")


# -- the model ----------------------------------------------------------------------------------------------------

def _companion(den) -> tuple[np.ndarray, np.ndarray]:
    """Controllable canonical form of 1/A(s): states (1, s, s^2)/A(s) u; ``(A (3, 3), B (3,))``."""
    a1, a2, a3 = den
    a = np.zeros((ORDER, ORDER))
    a[:-1, 1:] = np.eye(ORDER - 1)
    a[-1] = (-a3, -a2, -a1)
    b = np.zeros(ORDER)
    b[-1] = 1.0
    return a, b


def _zoh(den, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold transition over each step (s): ``(Phi (k, 3, 3), Gamma (k, 3))``."""
    a, b = _companion(den)
    aug = np.zeros((ORDER + 1, ORDER + 1))
    aug[:ORDER, :ORDER], aug[:ORDER, ORDER] = a, b
    # one matrix exponential per distinct step (to 1e-12 s): a jittered log has few
    uniq, inv = np.unique(np.round(np.asarray(steps, float), 12), return_inverse=True)
    e = _expm(uniq[:, None, None] * aug)[inv.ravel()]
    return e[:, :ORDER, :ORDER], e[:, :ORDER, ORDER]


def _expm(m: np.ndarray) -> np.ndarray:
    """``exp`` of each of a stack of small matrices ``(k, n, n)``: scaling and squaring of a Taylor series
    (:data:`_TAYLOR_TERMS` terms at norm <= 1/2: a remainder below 1e-21). ``scipy.linalg.expm`` takes
    milliseconds on these companion blocks; this takes microseconds."""
    norm = float(np.max(np.sum(np.abs(m), axis=-2))) if m.size else 0.0
    sq = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    x = m / 2.0 ** sq
    term = np.broadcast_to(np.eye(m.shape[-1]), m.shape).copy()
    out = term.copy()
    for k in range(1, _TAYLOR_TERMS + 1):
        term = term @ x / k
        out += term
    for _ in range(sq):
        out = out @ out
    return out


def _states_uniform(den, h: float, du: np.ndarray) -> np.ndarray:
    """The canonical states ``(n, m, 3)`` at the samples of a uniform grid (step ``h``, s) driven from rest by
    ``du`` (n, m) held between samples, by a recursive filter."""
    phi, gam = (x[0] for x in _zoh(den, np.array([h])))
    num, a_d = ss2tf(phi, gam[:, None], np.eye(ORDER), np.zeros((ORDER, 1)))
    w = lfilter([1.0], a_d, du, axis=0)
    return np.stack([lfilter(row, [1.0], w, axis=0) for row in num], axis=-1)


def _states_general(den, t: np.ndarray, du: np.ndarray, delay: float) -> np.ndarray:
    """The canonical states ``(n, m, 3)`` at ``t`` (any increasing grid, s) driven from rest by ``du`` (n, m)
    held between samples and delayed by ``delay`` (s): exact on each piece between the samples and the
    instants where a delayed input changes."""
    tol = 1e-6 * float(np.min(np.diff(t))) if t.size > 1 else 0.0  # closer instants are one
    shifted = t + delay
    edges = np.union1d(t, shifted[shifted < t[-1]])
    edges = edges[np.r_[True, np.diff(edges) > tol]]
    src = np.searchsorted(t, 0.5 * (edges[:-1] + edges[1:]) - delay, side="right") - 1
    held = np.where((src >= 0)[:, None], du[np.maximum(src, 0)], 0.0)
    phi, gam = _zoh(den, np.diff(edges))
    drive = gam[:, :, None] * held[:, None, :]
    x = np.zeros((ORDER, du.shape[1]))
    out = np.empty((edges.size, ORDER, du.shape[1]))
    out[0] = x
    for i in range(edges.size - 1):
        x = phi[i] @ x + drive[i]
        out[i + 1] = x
    at = np.clip(np.searchsorted(edges, t - tol), 0, edges.size - 1)
    return np.swapaxes(out[at], 1, 2)


def _shift(x: np.ndarray, d: int) -> np.ndarray:
    """``x`` delayed by ``d`` samples along axis 0, zeros (rest) before."""
    if d <= 0:
        return x
    out = np.zeros_like(x)
    if d < x.shape[0]:
        out[d:] = x[:-d]
    return out


def _whole(x: float) -> int | None:
    """``x`` as an int if it is one within :data:`_UNIFORM_RTOL`, else None."""
    k = round(x)
    return int(k) if abs(x - k) <= _UNIFORM_RTOL * max(1.0, abs(x)) else None


def _uniform_step(t: np.ndarray) -> float | None:
    """The step of ``t`` if it is uniform (within :data:`_UNIFORM_RTOL`), else None, s."""
    if t.size < 2:
        return None
    dt = np.diff(t)
    h = float(np.mean(dt))
    return h if np.max(np.abs(dt - h)) <= _UNIFORM_RTOL * h else None


@dataclass(frozen=True)
class LinearBaseline:
    """``y(s) = sum_j B_j(s) / A(s) e^{-s tau} u_j(s) + y_offset`` with ``A(s) = s^3 + a1 s^2 + a2 s + a3``.

    Attributes
    ----------
    den : tuple of 3 float
        ``(a1, a2, a3)`` in 1/s, 1/s^2, 1/s^3; A(s) must be stable (Routh-Hurwitz).
    num : tuple of tuples of 3 float
        Per input j, ``(b_j2, b_j1, b_j0)``: output unit per input unit times 1/s, 1/s^2, 1/s^3 (so that
        ``b_j0 / a3`` is the input's static gain, e.g. rad/Pa).
    delay_s : float
        Dead time ``tau`` of every input, s (>= 0).
    input_offsets : tuple of float
        The operating point of each input (its mean over the fit logs), SI.
    output_offset : float
        The output at that operating point, SI: the model's static line is
        ``y_offset + sum_j G_j(0) (u_j - u_j_offset)``.
    input_names : tuple of str
        The inputs' names, e.g. ``("p1_Pa", "p2_Pa")`` or ``("p_Pa",)``.
    output_name : str
        The output's name, ``"theta_rad"`` or ``"x_m"``.

    References
    ----------
    Ljung, System Identification (1999), output-error models.
    """

    den: tuple[float, float, float]
    num: tuple[tuple[float, float, float], ...]
    delay_s: float
    input_offsets: tuple[float, ...]
    output_offset: float
    input_names: tuple[str, ...]
    output_name: str

    def __post_init__(self):
        names = _names("input_names", self.input_names)
        m = len(names)
        den = _floats("den", self.den, ORDER)
        _check_den(den)
        if isinstance(self.num, (str, bytes)) or not hasattr(self.num, "__len__") or len(self.num) != m:
            raise ParameterError(f"`num` must hold one numerator per input ({m}); got {self.num!r}")
        num = tuple(_floats(f"num[{j}]", row, ORDER) for j, row in enumerate(self.num))
        if not isinstance(self.output_name, str) or not self.output_name:
            raise ParameterError(f"`output_name` must be a non-empty string; got {self.output_name!r}")
        object.__setattr__(self, "input_names", names)
        object.__setattr__(self, "den", den)
        object.__setattr__(self, "num", num)
        object.__setattr__(self, "delay_s", validate_nonnegative("delay_s", self.delay_s, "s"))
        object.__setattr__(self, "input_offsets", _floats("input_offsets", self.input_offsets, m))
        object.__setattr__(self, "output_offset", validate_finite("output_offset", self.output_offset))

    @property
    def dc_gains(self) -> np.ndarray:
        """Static gain of each input, ``b_j0 / a3`` (output unit per input unit)."""
        *_, a3 = self.den
        return np.array([b0 for *_, b0 in self.num]) / a3

    def poles(self) -> np.ndarray:
        """The roots of A(s), 1/s (all with a negative real part)."""
        return np.roots((1.0, *self.den))

    def simulate(self, t, inputs, y0=None) -> np.ndarray:
        """The output at ``t`` driven by ``inputs`` from rest at the first sample.

        Parameters
        ----------
        t : array (n,)
            Times, s, strictly increasing; uniform or not (each step is integrated exactly, the inputs
            held from one sample to the next).
        inputs : array (n, m)
            The inputs in SI, in the order of :attr:`input_names` (a 1-D array for one input).
        y0 : float, optional
            The output at ``t[0]`` (the measured one, SI). Default: the model's own equilibrium under
            ``inputs[0]``.

        Returns
        -------
        array (n,)
            ``y0 + sum_j G_j (u_j - u_j(t0))``, the inputs delayed by :attr:`delay_s`, SI.

        References
        ----------
        Ljung, System Identification (1999), output-error models (the simulated, not predicted, output).
        """
        tt = _time("t", t)
        u = _matrix("inputs", inputs, tt.size, len(self.input_names))
        du = u - u[0]
        if y0 is None:
            y0 = self.output_offset + float(self.dc_gains @ (u[0] - np.array(self.input_offsets)))
        y0 = validate_finite("y0", y0)
        h = _uniform_step(tt)
        d = None if h is None else _whole(self.delay_s / h)
        if d is None:  # uneven steps, or a delay between samples: integrate piece by piece
            x = _states_general(self.den, tt, du, self.delay_s)
        else:
            x = _shift(_states_uniform(self.den, h, du), d)
        return y0 + np.einsum("nmk,mk->n", x, self._state_gains())

    def _state_gains(self) -> np.ndarray:
        """``(m, 3)``: the numerators in the canonical states' order (1, s, s^2)."""
        return np.array([row[::-1] for row in self.num])

    def to_dict(self) -> dict:
        """Plain floats, lists and strings (a TOML table); :meth:`from_dict` reads it back."""
        return {"den": list(self.den), "num": [list(r) for r in self.num], "delay_s": self.delay_s,
                "input_offsets": list(self.input_offsets), "output_offset": self.output_offset,
                "input_names": list(self.input_names), "output_name": self.output_name}

    @classmethod
    def from_dict(cls, d) -> LinearBaseline:
        """The model of a :meth:`to_dict` table; :class:`ParameterError` names a missing, unknown or bad key."""
        if not isinstance(d, dict):
            raise ParameterError(f"a linear baseline must be a table; got {type(d).__name__}")
        missing = [k for k in _KEYS if k not in d]
        unknown = sorted(set(d) - set(_KEYS))
        if missing or unknown:
            raise ParameterError(f"the linear baseline's table needs the keys {', '.join(_KEYS)}; "
                                 f"missing: {', '.join(missing) or 'none'}; unknown: {', '.join(unknown) or 'none'}")
        return cls(**{k: d[k] for k in _KEYS})


def rms_errors(model: LinearBaseline, logs) -> dict:
    """rms of (simulated - measured output) per log (by name) and ``"pooled"`` over every sample, SI.

    Each log is simulated from rest at its first sample with its first measured output (as in the fit).
    """
    errs = {}
    for i, log in enumerate(_sequence(logs)):
        t, u, y, name = _check_log(i, log, len(model.input_names), 1)
        errs[f"{name}#{i}" if name in errs else name] = model.simulate(t, u, y0=y[0]) - y
    if not errs:
        raise DataError("`logs` must hold at least one log")
    out = {k: float(np.sqrt(np.mean(e ** 2))) for k, e in errs.items()}
    out["pooled"] = float(np.sqrt(np.mean(np.concatenate(list(errs.values())) ** 2)))
    return out


def _sequence(logs) -> list:
    """``logs`` as a list (:class:`DataError` if it is not a sequence of logs)."""
    if isinstance(logs, (str, bytes)) or not hasattr(logs, "__iter__"):
        raise DataError(f"`logs` must be a sequence of BaselineData; got {type(logs).__name__}")
    return list(logs)


def _check_log(i: int, log, m: int, least: int = MIN_SAMPLES):
    """``(t, inputs, output, name)`` of ``logs[i]``, validated."""
    for attr in ("t", "inputs", "output"):
        if not hasattr(log, attr):
            raise DataError(f"`logs[{i}]` must have .t, .inputs and .output (a BaselineData); "
                            f"got {type(log).__name__}")
    t = _time(f"logs[{i}].t", log.t, least)
    u = _matrix(f"logs[{i}].inputs", log.inputs, t.size, m)
    y = _vector(f"logs[{i}].output", log.output, t.size)
    return t, u, y, str(getattr(log, "name", f"log{i}"))


# -- the fit ------------------------------------------------------------------------------------------------------

class _Grid(NamedTuple):
    """One fit log on the uniform grid: deviations from its first sample, scaled (``du`` (n, m), ``dy`` (n,),
    dimensionless), and its first inputs and output (SI)."""

    du: np.ndarray
    dy: np.ndarray
    u0: np.ndarray
    y0: float


def _resample(t: np.ndarray, u: np.ndarray, y: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``(inputs, output)`` on the grid ``t[0] + k h``: inputs held (the last sample at or before), output
    interpolated linearly."""
    n = int(math.floor((t[-1] - t[0]) / h + 1e-6)) + 1
    grid = t[0] + h * np.arange(n)
    idx = np.clip(np.searchsorted(t, grid + 1e-9 * h, side="right") - 1, 0, t.size - 1)
    return u[idx], np.interp(grid, t, y)


def _prepare(data, h: float) -> tuple[list[_Grid], np.ndarray, float]:
    """The fit logs on the grid of step ``h`` (s), with the inputs' and the output's scales (SI)."""
    raw = [_resample(t, u, y, h) for t, u, y, _ in data]
    du = np.concatenate([u - u[0] for u, _ in raw])
    dy = np.concatenate([y - y[0] for _, y in raw])
    su = np.sqrt(np.mean(du ** 2, axis=0))
    if not np.any(su > 0.0):
        raise DataError("`logs` never change their inputs: there is no response to fit")
    su = np.where(su > 0.0, su, 1.0)
    sy = float(np.sqrt(np.mean(dy ** 2))) or 1.0
    return [_Grid((u - u[0]) / su, (y - y[0]) / sy, u[0], float(y[0])) for u, y in raw], su, sy


def _delay_grid(delays_s, h: float) -> np.ndarray:
    """The candidate dead times as whole samples of ``h`` (s): ``delays_s`` rounded, else 0 to
    :data:`MAX_DELAY_S`."""
    if delays_s is None:
        return np.arange(int(round(MAX_DELAY_S / h)) + 1)
    try:
        vals = np.atleast_1d(np.asarray(delays_s, dtype=float))
    except (TypeError, ValueError):
        vals = np.empty((0, 0))
    if vals.ndim != 1 or vals.size == 0:
        raise ParameterError(f"`delays_s` must be a non-empty list of dead times in s; got {delays_s!r}")
    for i, v in enumerate(vals):
        validate_nonnegative(f"delays_s[{i}]", float(v), "s")
    return np.unique(np.round(vals / h).astype(int))


def _den(theta: np.ndarray) -> tuple[float, float, float]:
    """A(s) = (s + r)(s^2 + c1 s + c2) from ``theta = log(r, c1, c2)``: ``(a1, a2, a3)``."""
    r, c1, c2 = np.exp(theta)
    return (float(c1 + r), float(c2 + r * c1), float(r * c2))


def _bounds(h: float) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of ``log(r, c1, c2)``: poles between about 1e-4 1/s and the grid's Nyquist rate (pi / h)."""
    w = math.pi / h
    return np.log([1e-4, 1e-4, 1e-8]), np.log([w, 2.0 * w, w * w])


def _theta_from_z(z: np.ndarray, h: float) -> np.ndarray:
    """``log(r, c1, c2)`` of the continuous poles ``log(z) / h`` of discrete poles ``z``, made stable and slower
    than the Nyquist rate (a negative real ``z`` is read as the real pole ``log|z| / h``)."""
    lo, hi = _bounds(h)
    neg = (np.abs(z.imag) <= 1e-12) & (z.real < 0.0)
    s = np.where(neg, np.log(np.abs(z) + 1e-300) / h + 0j, np.log(z.astype(complex) + 1e-300) / h)
    s = -np.maximum(np.abs(s.real), 1e-3) + 1j * s.imag
    s = s * np.minimum(1.0, 0.9 * math.pi / h / np.abs(s))
    real = np.abs(s.imag) <= 1e-9 * np.abs(s)
    order = np.argsort(np.where(real, -np.abs(s), np.inf))  # the fastest real pole first
    r, p, q = s[order[0]].real, s[order[1]], s[order[2]]
    theta = np.log([-r, max(-(p + q).real, 1e-4), max((p * q).real, 1e-8)])
    return np.clip(theta, lo + 1e-6, hi - 1e-6)


def _arx(grids: list[_Grid], d: int, h: float) -> tuple[float, np.ndarray]:
    """Equation-error (ARX) fit ``A(q) y = B(q) u(k - d)`` of the discretised model at delay ``d`` samples:
    its cost and its poles as a start ``log(r, c1, c2)``."""
    rows, target = [], []
    for g in grids:
        ys = [-_shift(g.dy, k) for k in range(1, ORDER + 1)]
        us = [_shift(g.du, d + k) for k in range(1, ORDER + 1)]
        rows.append(np.column_stack([*ys, *us]))
        target.append(g.dy)
    a, b = np.concatenate(rows), np.concatenate(target)
    coef, *_ = np.linalg.lstsq(a, b, rcond=None)
    cost = float(np.sum((a @ coef - b) ** 2))
    return cost, _theta_from_z(np.roots(np.r_[1.0, coef[:ORDER]]), h)


def _regressors(theta: np.ndarray, grids: list[_Grid], h: float) -> list[np.ndarray]:
    """Per log, the canonical states ``(n, 3 m)`` at zero delay: the output is linear in them."""
    den = _den(theta)
    return [_states_uniform(den, h, g.du).reshape(g.dy.size, -1) for g in grids]


def _project(xs: list[np.ndarray], grids: list[_Grid], d: int) -> tuple[np.ndarray, np.ndarray]:
    """The numerators (state order, ``(3 m,)``) that best fit at delay ``d`` samples and the residual
    (simulated - measured, scaled) over every sample."""
    shifted = [_shift(x, d) for x in xs]
    gram = sum(x.T @ x for x in shifted)
    rhs = sum(x.T @ g.dy for x, g in zip(shifted, grids))
    norm = np.sqrt(np.diag(gram))
    norm = np.where(norm > 0.0, norm, 1.0)
    # the states of (1, s, s^2) / A(s), scaled to unit norm, are well conditioned: the normal equations are safe
    coef = np.linalg.lstsq(gram / np.outer(norm, norm), rhs / norm, rcond=None)[0] / norm
    return coef, np.concatenate([x @ coef - g.dy for x, g in zip(shifted, grids)])


def _refine(theta: np.ndarray, grids: list[_Grid], h: float, d: int) -> np.ndarray:
    """The output-error fit of the denominator at delay ``d`` samples (numerators projected out)."""
    def resid(th):
        return _project(_regressors(th, grids, h), grids, d)[1]

    return least_squares(resid, theta, bounds=_bounds(h), method="trf", max_nfev=200, ftol=_TOL,
                         xtol=_TOL).x


def _scan(theta: np.ndarray, grids: list[_Grid], h: float, delays: np.ndarray) -> tuple[int, float]:
    """The delay (samples) of ``delays`` with the least output-error cost at denominator ``theta``, and it."""
    xs = _regressors(theta, grids, h)
    costs = [float(np.sum(_project(xs, grids, int(d))[1] ** 2)) for d in delays]
    k = int(np.argmin(costs))
    return int(delays[k]), costs[k]


def _alternate(theta: np.ndarray, d: int, grids: list[_Grid], h: float, delays: np.ndarray
               ) -> tuple[np.ndarray, int]:
    """Refine the denominator at delay ``d`` and rescan the delays in turn until the delay stays put
    (at most :data:`_MAX_ITER` rounds): ``(log(r, c1, c2), delay in samples)``."""
    for _ in range(_MAX_ITER):
        theta = _refine(theta, grids, h, d)
        best, _ = _scan(theta, grids, h, delays)
        if best == d:
            break
        d = best
    return theta, d


def _coarse_start(grids: list[_Grid], h: float, delays: np.ndarray) -> tuple[np.ndarray, int]:
    """The start of the fit on the grid of step ``h`` (s): every :math:`q`-th sample (``q h`` about
    :data:`COARSE_STEP_S`), the ARX fit at each coarse delay, the best one refined by output error; its
    ``(log(r, c1, c2), delay in samples of h)``. The coarse grid conditions the ARX estimate (its lags are
    less alike) and makes the first, longest output-error search cheap."""
    q = max(1, int(COARSE_STEP_S / h + 1e-9))
    coarse = [_Grid(g.du[::q], g.dy[::q], g.u0, g.y0) for g in grids]
    cd = np.unique(np.round(delays / q).astype(int))
    starts = [_arx(coarse, int(k), q * h) for k in cd]
    k = int(np.argmin([c for c, _ in starts]))
    theta, _ = _alternate(starts[k][1], int(cd[k]), coarse, q * h, cd)  # within the fine grid's bounds too
    return theta, _scan(theta, grids, h, delays)[0]


def fit_baseline(logs, *, input_names, output_name: str, delays_s=None) -> LinearBaseline:
    """Fit the linear baseline to ``logs`` by output-error least squares.

    Parameters
    ----------
    logs : sequence of BaselineData
        The fit logs (``.t`` s, ``.inputs`` (n, m) SI, ``.output`` (n,) SI, ``.name``); each is simulated
        from rest at its first sample (inputs at their first value, output at its first measured value)
        and resampled onto one uniform grid, the logs' median step.
    input_names : sequence of str
        The names of the ``m`` inputs (e.g. ``("p1_Pa", "p2_Pa")``).
    output_name : str
        The output's name (``"theta_rad"`` or ``"x_m"``).
    delays_s : sequence of float, optional
        Candidate dead times, s, each rounded to whole samples of the grid; default 0 to
        :data:`MAX_DELAY_S` in steps of one sample. The one with the least output-error cost is kept.

    Returns
    -------
    LinearBaseline
        With ``input_offsets`` the inputs' mean over every fit sample and ``output_offset`` the best
        constant for simulations started at the model's own equilibrium (``y0=None``).

    References
    ----------
    Ljung, System Identification (1999), output-error models (Section 4.2), the equation-error (ARX)
    start (Section 7.3) and separable least squares (Section 10.1).
    """
    names = _names("input_names", input_names)
    if not isinstance(output_name, str) or not output_name:
        raise ParameterError(f"`output_name` must be a non-empty string; got {output_name!r}")
    data = [_check_log(i, log, len(names)) for i, log in enumerate(_sequence(logs))]
    if not data:
        raise DataError("`logs` must hold at least one log")
    h = float(f"{np.median(np.concatenate([np.diff(t) for t, *_ in data])):.9g}")  # 0.01, not 0.00999999999999
    grids, su, sy = _prepare(data, h)
    delays = _delay_grid(delays_s, h)
    shortest = min(float(t[-1] - t[0]) for t, *_ in data)
    if delays_s is None:
        delays = delays[delays * h < shortest]
    elif delays.max() * h >= shortest:
        raise ParameterError(f"`delays_s` must be shorter than the shortest log ({shortest:g} s): a dead time as "
                             f"long sees none of its inputs; got up to {delays.max() * h:g} s")
    theta, d = _coarse_start(grids, h, delays)
    theta, d = _alternate(theta, d, grids, h, delays)
    coef, resid = _project(_regressors(theta, grids, h), grids, d)
    gains = coef.reshape(len(names), ORDER) * sy / su[:, None]
    u_off = np.mean(np.concatenate([u for _, u, _, _ in data]), axis=0)
    model = LinearBaseline(den=_den(theta), num=tuple(tuple(row[::-1]) for row in gains), delay_s=d * h,
                           input_offsets=tuple(u_off), output_offset=0.0, input_names=names,
                           output_name=output_name)
    starts_y = np.concatenate([np.full(g.dy.size, g.y0 - model.dc_gains @ (g.u0 - u_off)) for g in grids])
    return replace(model, output_offset=float(np.mean(starts_y - sy * resid)))
