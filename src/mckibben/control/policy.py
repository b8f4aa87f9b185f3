"""A learned policy as a controller: a small MLP (or linear map) in plain numpy, weights from a ``.npz`` file.

The observation contract is the one of the environment ``mckibben/MuscleLift-v0``
with ``observation="position"``: at each control sample ``k`` of period ``h`` (s)
the policy sees::

    obs_k = [x_k, v_k, x_ref_k, p_cmd_(k-1)]

* ``x_k``: the measured contraction, m (the controller's ``x``);
* ``v_k = (x_k - x_(k-1)) / h``, m/s, with ``x_(-1) = x_0`` (the first sample has ``v = 0``);
* ``x_ref_k``: the target, m (the controller's ``x_ref``);
* ``p_cmd_(k-1)``: the pressure command of the previous period, Pa (0 at the first sample).

It normalises ``o = (obs - obs_mean) / obs_scale`` and maps ``o`` through its layers
``h_(i+1) = act(W_i h_i + b_i)`` (no activation after the last layer) to one number
``a``, the action, in bar. The action mode makes it a pressure ``P_k`` in bar:

* ``"pressure"``: ``P_k = clip(a, 0, p_max_bar)``;
* ``"increment"``: ``P_k = clip(P_(k-1) + clip(a, -max_increment_bar, max_increment_bar), 0, p_max_bar)``;

and, if the file has ``max_rate_bar_per_s`` (the environment's rate limit, 20 bar/s by
default there), ``P_k`` is first held within ``P_(k-1) +- max_rate_bar_per_s h``, as the
environment and the rig loop do, so that ``p_cmd`` is the command the environment showed
in training, in simulation and on the rig alike.

The controller's command is ``u_k = P_k / p_max_bar`` in [0, 1]: on the rig twin
``p_max_bar`` must be the converter's full scale (the twin's command scale; see
:meth:`PolicyController.check_command_scale`), on the phenomenological plant ``u`` is
the activation (the environment's ``P_max`` maps it). A non-finite action (an overflow
of the network on absurd inputs) is a fault: the law returns NaN and keeps its state, so
the rig loop stops and vents at once (``controller_nonfinite``), as the environment
vents and ends the episode; ``simulate`` reports the run as diverged. The state keeps ``x_prev`` (m) and
``p_prev`` (Pa), the policy's own last command: where the rig loop rate-limits or
clamps the pressure further (a lower ceiling), ``p_cmd`` is what the policy commanded.

The file (:func:`save_policy`, :func:`load_policy`) holds ``w0, b0, w1, b1, ...``
(``W_i`` of shape ``(n_out, n_in)``, at most :data:`MAX_LAYERS` layers of at most
:data:`MAX_UNITS` units and :data:`MAX_WEIGHTS` numbers in all), ``activation``
(``"tanh"``, ``"relu"`` or ``"identity"``), ``obs_names`` (exactly
``["x", "v", "x_ref", "p_cmd"]``), ``obs_mean`` and ``obs_scale`` (length 4, in the
observation's units; scale > 0), ``action`` (``"pressure"`` or ``"increment"``),
``p_max_bar`` (> 0), ``max_increment_bar`` (> 0; increment mode), ``period`` (s, the
training control period, the controller's default) and, optionally, ``max_rate_bar_per_s``
(> 0, bar/s). Files are read with
``allow_pickle=False``.

One compiled law, :func:`policy_law`, does the features, the forward pass, the action
mode and the clip; :meth:`Policy.forward` is the same network in vectorised numpy.
"""

from __future__ import annotations

import math
import os
import zipfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Callable, ClassVar, Mapping, Sequence

import numpy as np
from numba import njit

from .._io import output_file
from .._validate import validate_positive
from ..errors import DataError, OutputError, ParameterError
from ..layout import Layout
from ..models.mckibben import BAR
from .base import Controller

__all__ = [
    "Policy",
    "PolicyController",
    "save_policy",
    "load_policy",
    "policy_law",
    "OBS",
    "OBS_NAMES",
    "ACTIVATIONS",
    "ACTIONS",
    "HEADER",
    "STATE",
    "MAX_LAYERS",
    "MAX_UNITS",
    "MAX_WEIGHTS",
]

OBS_NAMES = ("x", "v", "x_ref", "p_cmd")
"""The observation's entries, in order (the file's ``obs_names``)."""
OBS = Layout(*OBS_NAMES, units=("m", "m/s", "m", "Pa"))
"""The observation vector: contraction (m), its difference quotient (m/s), target (m), last command (Pa)."""
OBS_X, OBS_V, OBS_X_REF, OBS_P_CMD = OBS.indices
ACTIVATIONS = ("tanh", "relu", "identity")
"""Hidden-layer activations (their position is the code in the parameter array)."""
ACTIONS = ("pressure", "increment")
"""Action modes (their position is the code in the parameter array)."""
MAX_LAYERS = 4
"""Most layers (weight matrices) a policy may have."""
MAX_UNITS = 256
"""Widest hidden layer."""
MAX_WEIGHTS = 100_000
"""Most numbers (weights and biases together) a policy may have."""
MAX_FILE_BYTES = 16 * MAX_WEIGHTS + (1 << 16)
"""Largest uncompressed content of a policy file, bytes (the weights in float64, twice, plus the small keys)."""

_ACT_TANH, _ACT_RELU, _ACT_IDENTITY = range(len(ACTIVATIONS))
_MODE_PRESSURE, _MODE_INCREMENT = range(len(ACTIONS))

HEADER = Layout(
    "n_layers", "activation", "action", "p_max_bar", "max_increment_bar", "max_rate_bar_per_s",
    *(f"mean_{n}" for n in OBS_NAMES), *(f"scale_{n}" for n in OBS_NAMES),
    *(f"width_{i}" for i in range(MAX_LAYERS + 1)),
    units=("", "", "", "bar", "bar", "bar/s", *OBS.units, *OBS.units, *("",) * (MAX_LAYERS + 1)),
)
"""The fixed head of the parameter array; the flat weights ``w_0 ... w_(n-1)`` follow it
(per layer: ``W_i`` row by row, then ``b_i``); ``max_rate_bar_per_s`` 0: no rate limit. ``width_0`` is 4 (the observation),
``width_(n_layers)`` is 1 (the action), the unused widths are 0."""
N_LAYERS = HEADER.index("n_layers")
ACTIVATION = HEADER.index("activation")
ACTION = HEADER.index("action")
P_MAX_BAR = HEADER.index("p_max_bar")
MAX_INCREMENT_BAR = HEADER.index("max_increment_bar")
MAX_RATE = HEADER.index("max_rate_bar_per_s")
MEAN_0 = HEADER.index("mean_x")
SCALE_0 = HEADER.index("scale_x")
WIDTH_0 = HEADER.index("width_0")
WEIGHTS_0 = HEADER.size

STATE = Layout("x_prev", "p_prev", units=("m", "Pa"))
"""State slots: the previous measurement ``x_prev`` (m) and the policy's previous command ``p_prev`` (Pa)."""
X_PREV, P_PREV = STATE.indices

_KEYS = ("activation", "obs_names", "obs_mean", "obs_scale", "action", "p_max_bar", "max_increment_bar", "period",
         "max_rate_bar_per_s")
_OPTIONAL = ("max_increment_bar", "max_rate_bar_per_s")
"""The file's keys besides the layers' ``w<i>``, ``b<i>``."""


# -- the compiled law ------------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def _activate(s, code):
    """The hidden activation ``code`` (position in :data:`ACTIVATIONS`) of ``s``."""
    if code == _ACT_TANH:
        return math.tanh(s)
    if code == _ACT_RELU:
        return s if s > 0.0 else 0.0
    return s


@njit(cache=True, error_model="numpy")
def _network(cp, x, v, x_ref, p_cmd):
    """The action ``a`` (bar) of the network packed in ``cp`` for the observation ``(x, v, x_ref, p_cmd)``."""
    h = np.empty(MAX_UNITS)
    g = np.empty(MAX_UNITS)
    h[OBS_X] = (x - cp[MEAN_0 + OBS_X]) / cp[SCALE_0 + OBS_X]
    h[OBS_V] = (v - cp[MEAN_0 + OBS_V]) / cp[SCALE_0 + OBS_V]
    h[OBS_X_REF] = (x_ref - cp[MEAN_0 + OBS_X_REF]) / cp[SCALE_0 + OBS_X_REF]
    h[OBS_P_CMD] = (p_cmd - cp[MEAN_0 + OBS_P_CMD]) / cp[SCALE_0 + OBS_P_CMD]
    n_layers = int(cp[N_LAYERS])
    act = int(cp[ACTIVATION])
    off = WEIGHTS_0
    n_in = int(cp[WIDTH_0])
    for layer in range(n_layers):
        n_out = int(cp[WIDTH_0 + layer + 1])
        bias = off + n_out * n_in
        for i in range(n_out):
            s = 0.0
            row = off + i * n_in
            for j in range(n_in):
                s += cp[row + j] * h[j]
            s += cp[bias + i]
            g[i] = s if layer == n_layers - 1 else _activate(s, act)
        off = bias + n_out
        n_in = n_out
        h, g = g, h
    return h[0]


@njit(cache=True, error_model="numpy")
def _pressure(cp, a, p_prev_bar, dt):
    """The command ``P_k`` (bar) of action ``a`` (bar) after ``P_(k-1) = p_prev_bar``, rate-limited over ``dt``
    (s) if the policy has a rate limit (``a`` finite)."""
    p_max = cp[P_MAX_BAR]
    if cp[ACTION] == _MODE_INCREMENT:
        d = cp[MAX_INCREMENT_BAR]
        a = p_prev_bar + min(max(a, -d), d)
    rate = cp[MAX_RATE]
    if rate > 0.0:
        a = min(max(a, p_prev_bar - rate * dt), p_prev_bar + rate * dt)
    return min(max(a, 0.0), p_max)


@njit(cache=True, error_model="numpy")
def policy_law(cp, cs, x_ref, x, dt):
    """The policy's compiled law (the shared controller signature).

    ``cp``: parameters (layout ``HEADER`` then the flat weights); ``cs``:
    state (layout ``STATE``), updated in place; ``x_ref``, ``x`` in m;
    ``dt`` = h in s. Returns ``u = P_k / p_max_bar`` in [0, 1]; 0 with the
    state unchanged if ``x_ref`` or ``x`` is not finite. See the module
    docstring for the observation and the action modes. A non-finite
    action returns NaN with the state unchanged: a fault, which the rig
    loop stops on (``controller_nonfinite``, vented at once).
    """
    if not (math.isfinite(x_ref) and math.isfinite(x)):
        return 0.0
    p_prev = cs[P_PREV]
    a = _network(cp, x, (x - cs[X_PREV]) / dt, x_ref, p_prev)
    if not math.isfinite(a):
        return math.nan
    p = _pressure(cp, a, p_prev / BAR, dt)
    cs[X_PREV] = x
    cs[P_PREV] = p * BAR
    return p / cp[P_MAX_BAR]


# -- the policy: validated arrays ------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Policy:
    """A validated policy network (see the module docstring for the maths and the file).

    Build one with :func:`load_policy` (or write one with :func:`save_policy`).

    Attributes
    ----------
    weights, biases : tuple of ndarray
        ``W_i`` of shape ``(n_out, n_in)`` and ``b_i`` of shape ``(n_out,)``;
        the action's unit is bar.
    activation : str
        One of :data:`ACTIVATIONS` (hidden layers only).
    obs_mean, obs_scale : ndarray
        Normalisation of the observation, its units (m, m/s, m, Pa); scale > 0.
    action : str
        ``"pressure"`` or ``"increment"``.
    p_max_bar : float
        Command ceiling and the command scale ``u = P / p_max_bar``, bar.
    max_increment_bar : float or None
        Largest increment per period, bar (increment mode).
    max_rate_bar_per_s : float or None
        Rate limit of the command, bar/s (None: none).
    period : float
        Training control period ``h``, s.
    source : str
        Where it was read from (for messages).
    """

    weights: tuple
    biases: tuple
    activation: str
    obs_mean: np.ndarray
    obs_scale: np.ndarray
    action: str
    p_max_bar: float
    max_increment_bar: float | None
    period: float
    source: str = "policy"
    max_rate_bar_per_s: float | None = None

    @property
    def widths(self) -> tuple[int, ...]:
        """Layer widths: 4 (the observation), the hidden widths, 1 (the action)."""
        return (self.weights[0].shape[1], *(w.shape[0] for w in self.weights))

    @property
    def n_weights(self) -> int:
        """Numbers in the network (weights and biases)."""
        return sum(w.size + b.size for w, b in zip(self.weights, self.biases))

    def forward(self, obs) -> np.ndarray:
        """The action ``a`` (bar) for observations ``obs`` of shape ``(..., 4)`` (m, m/s, m, Pa), vectorised.

        The same maths as the compiled law's network: ``o = (obs - obs_mean) /
        obs_scale``, ``h = act(W_i h + b_i)`` with no activation after the last
        layer. Returns an array of shape ``obs.shape[:-1]``, before the action mode.
        """
        o = np.asarray(obs, dtype=np.float64)
        if o.ndim < 1 or o.shape[-1] != OBS.size:
            raise ParameterError(f"`obs` must have shape (..., {OBS.size}) ({', '.join(OBS_NAMES)}); got {o.shape}")
        h = (o - self.obs_mean) / self.obs_scale
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = h @ w.T + b
            if i < last:
                h = _ACTIVATE_NP[self.activation](h)
        return h[..., 0]

    def header(self) -> np.ndarray:
        """The head of the compiled law's parameter array (layout :data:`HEADER`)."""
        widths = dict.fromkeys((f"width_{i}" for i in range(MAX_LAYERS + 1)), 0.0)
        widths.update({f"width_{i}": float(n) for i, n in enumerate(self.widths)})
        return HEADER.pack(
            n_layers=float(len(self.weights)), activation=float(ACTIVATIONS.index(self.activation)),
            action=float(ACTIONS.index(self.action)), p_max_bar=self.p_max_bar,
            max_increment_bar=self.max_increment_bar or 0.0, max_rate_bar_per_s=self.max_rate_bar_per_s or 0.0,
            **{f"mean_{n}": float(v) for n, v in zip(OBS_NAMES, self.obs_mean)},
            **{f"scale_{n}": float(v) for n, v in zip(OBS_NAMES, self.obs_scale)}, **widths,
        )

    def flat(self) -> np.ndarray:
        """The weights as the law reads them: per layer ``W_i`` row by row, then ``b_i``."""
        return np.concatenate([a for w, b in zip(self.weights, self.biases) for a in (w.ravel(), b)])

    def arrays(self) -> dict[str, np.ndarray]:
        """The file's keys and arrays (what :func:`save_policy` writes)."""
        out = {}
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            out[f"w{i}"], out[f"b{i}"] = w, b
        out.update(activation=np.array(self.activation), obs_names=np.array(OBS_NAMES), obs_mean=self.obs_mean,
                   obs_scale=self.obs_scale, action=np.array(self.action), p_max_bar=np.array(self.p_max_bar),
                   period=np.array(self.period))
        if self.max_increment_bar is not None:
            out["max_increment_bar"] = np.array(self.max_increment_bar)
        if self.max_rate_bar_per_s is not None:
            out["max_rate_bar_per_s"] = np.array(self.max_rate_bar_per_s)
        return out


_ACTIVATE_NP: dict[str, Callable] = {"tanh": np.tanh, "relu": lambda h: np.maximum(h, 0.0), "identity": lambda h: h}


# -- validation (shared by the file and save_policy) ----------------------------------------------------------
class _Named:
    """Names the keys in messages: the file's own keys, or ``save_policy``'s arguments."""

    def __init__(self, source: str, arguments: bool) -> None:
        self.source, self.arguments = source, arguments

    def __call__(self, key: str) -> str:
        if self.arguments and key[0] in "wb" and key[1:].isdigit():
            return f"{'weights' if key[0] == 'w' else 'biases'}[{key[1:]}]"
        return key

    def error(self, key: str, rule: str, got) -> DataError:
        return DataError(f"{self.source}: `{self(key)}` must {rule}; got {got}")


def _numbers(arrays: Mapping, key: str, name: _Named) -> np.ndarray:
    """``arrays[key]`` as a float64 array of real numbers, all finite."""
    a = arrays[key]
    if not isinstance(a, np.ndarray) or a.dtype.kind not in "fiu":
        kind = getattr(getattr(a, "dtype", None), "name", type(a).__name__)
        raise name.error(key, "be an array of real numbers", kind)
    a = a.astype(np.float64)  # a copy, read-only below: a loaded policy does not change under its users
    if not np.all(np.isfinite(a)):
        raise name.error(key, "be finite", f"{int(np.count_nonzero(~np.isfinite(a)))} non-finite value(s)")
    a.setflags(write=False)
    return a


def _scalar(arrays: Mapping, key: str, name: _Named, unit: str) -> float:
    """``arrays[key]``: one real number > 0 (``unit`` for the message)."""
    a = _numbers(arrays, key, name)
    if a.shape != ():
        raise name.error(key, "be one number (a 0-d array)", f"shape {a.shape}")
    v = float(a)
    if not v > 0.0:
        raise name.error(key, f"be > 0 {unit}".rstrip(), f"{v:g}")
    return v


def _text(arrays: Mapping, key: str, name: _Named, choices: tuple[str, ...]) -> str:
    """``arrays[key]``: one string among ``choices``."""
    a = arrays[key]
    value = a.item() if isinstance(a, np.ndarray) and a.shape == () and a.dtype.kind == "U" else a
    if not isinstance(value, str) or value not in choices:
        raise name.error(key, f"be one of {', '.join(repr(c) for c in choices)}", repr(value))
    return value


def _layer_count(arrays: Mapping, name: _Named) -> int:
    """The number of layers: ``w0, b0 ... w(n-1), b(n-1)``, each present, nothing else."""
    n = sum(1 for k in arrays if k[:1] == "w" and k[1:].isdigit())
    if n == 0:
        raise name.error("w0", "be present (the first layer's weights)", "no layer")
    if n > MAX_LAYERS:
        raise name.error(f"w{n - 1}", f"not exist: a policy has at most {MAX_LAYERS} layers", f"{n} layers")
    for key in (f"{c}{i}" for i in range(n) for c in "wb"):
        if key not in arrays:
            raise name.error(key, f"be present (layer {key[1:]} of {n})", "no such key")
    return n


def _layers(arrays: Mapping, name: _Named) -> tuple[tuple, tuple]:
    """The validated ``(weights, biases)``: chained shapes ``4 -> ... -> 1``, widths <= MAX_UNITS, finite."""
    n = _layer_count(arrays, name)
    weights, biases, n_in, total = [], [], OBS.size, 0
    for i in range(n):
        w, b = _numbers(arrays, f"w{i}", name), _numbers(arrays, f"b{i}", name)
        n_out = 1 if i == n - 1 else (w.shape[0] if w.ndim == 2 else 0)
        if w.ndim != 2 or w.shape[1] != n_in or w.shape[0] != n_out or not 1 <= n_out <= MAX_UNITS:
            want = (f"(1, {n_in}) (the last layer gives one action)" if i == n - 1
                    else f"(n_out, {n_in}) with 1 <= n_out <= {MAX_UNITS}")
            raise name.error(f"w{i}", f"have shape {want}", f"shape {w.shape}")
        if b.shape != (n_out,):
            raise name.error(f"b{i}", f"have shape ({n_out},)", f"shape {b.shape}")
        total += w.size + b.size
        if total > MAX_WEIGHTS:
            raise name.error(f"w{i}", f"keep the policy within {MAX_WEIGHTS} weights and biases", f"{total} so far")
        weights.append(w)
        biases.append(b)
        n_in = n_out
    return tuple(weights), tuple(biases)


def _normalisation(arrays: Mapping, name: _Named) -> tuple[np.ndarray, np.ndarray]:
    """``obs_names`` exactly :data:`OBS_NAMES`; ``obs_mean``, ``obs_scale`` of length 4, scale > 0."""
    names = arrays["obs_names"]
    listed = names.tolist() if isinstance(names, np.ndarray) and names.dtype.kind == "U" else names
    if not isinstance(listed, list) or listed != list(OBS_NAMES):
        raise name.error("obs_names", f"be exactly {list(OBS_NAMES)} (MuscleLift-v0's observation)", repr(listed))
    out = []
    for key in ("obs_mean", "obs_scale"):
        a = _numbers(arrays, key, name)
        if a.shape != (OBS.size,):
            raise name.error(key, f"have shape ({OBS.size},) ({', '.join(OBS_NAMES)})", f"shape {a.shape}")
        out.append(a)
    if not np.all(out[1] > 0.0):
        raise name.error("obs_scale", "be > 0 in every entry (m, m/s, m, Pa)", out[1].tolist())
    return out[0], out[1]


def _parse(arrays: Mapping, name: _Named) -> Policy:
    """A :class:`Policy` from the file's keys (or save_policy's arguments under those keys), every rule checked."""
    unknown = sorted(k for k in arrays if k not in _KEYS and not (k[:1] in "wb" and k[1:].isdigit()))
    if unknown:
        raise name.error(unknown[0], f"not be there: a policy file holds w<i>, b<i>, {', '.join(_KEYS)}",
                         f"the key {unknown[0]!r}")
    for key in (k for k in _KEYS if k not in _OPTIONAL):
        if key not in arrays:
            raise name.error(key, "be present", "no such key")
    weights, biases = _layers(arrays, name)
    activation = _text(arrays, "activation", name, ACTIVATIONS)
    mean, scale = _normalisation(arrays, name)
    action = _text(arrays, "action", name, ACTIONS)
    increment = None
    if action == "increment" and "max_increment_bar" not in arrays:
        raise name.error("max_increment_bar", "be present for action 'increment' (> 0 bar)", "no such key")
    if "max_increment_bar" in arrays:
        increment = _scalar(arrays, "max_increment_bar", name, "bar")
    rate = _scalar(arrays, "max_rate_bar_per_s", name, "bar/s") if "max_rate_bar_per_s" in arrays else None
    return Policy(weights, biases, activation, mean, scale, action, _scalar(arrays, "p_max_bar", name, "bar"),
                  increment, _scalar(arrays, "period", name, "s"), name.source, rate)


# -- the file ----------------------------------------------------------------------------------------------------
def save_policy(path, weights: Sequence, biases: Sequence, *, activation: str, obs_mean, obs_scale, action: str,
                p_max_bar: float, period: float, max_increment_bar: float | None = None,
                max_rate_bar_per_s: float | None = None) -> Path:
    """Write a policy file (``.npz``, read back by :func:`load_policy`); every argument is validated first.

    Parameters
    ----------
    path : str or Path
        The file to write (exactly this name; its folders are created).
    weights, biases : sequence of array_like
        ``W_i`` of shape ``(n_out, n_in)`` and ``b_i`` of shape ``(n_out,)``,
        from 4 inputs to 1 output, at most 4 layers of at most 256 units; the
        action's unit is bar.
    activation : str
        ``"tanh"``, ``"relu"`` or ``"identity"`` (hidden layers).
    obs_mean, obs_scale : array_like
        Normalisation of ``[x, v, x_ref, p_cmd]`` (m, m/s, m, Pa); scale > 0.
    action : str
        ``"pressure"`` (the action is the command, bar) or ``"increment"``
        (its change per period, bar).
    p_max_bar : float
        Command ceiling and scale (``u = P / p_max_bar``), bar (> 0).
    period : float
        Training control period ``h``, s (> 0).
    max_increment_bar : float, optional
        Largest increment per period, bar (> 0; required in increment mode).
    max_rate_bar_per_s : float, optional
        Rate limit of the command, bar/s (> 0): give the environment's (``max_rate_bar_per_s``,
        20 bar/s by default) so that a simulation shows the policy what its training did.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    DataError
        An argument breaks a rule of the file (the message names it).
    OutputError
        The file cannot be written.
    """
    arrays = _argument_arrays(weights, biases, activation, obs_mean, obs_scale, action, p_max_bar, period,
                              max_increment_bar, max_rate_bar_per_s)
    policy = _parse(arrays, _Named("save_policy", arguments=True))
    p = output_file(path)
    try:
        with p.open("wb") as f:
            np.savez(f, **policy.arrays())
    except OSError as exc:
        raise OutputError(f"`path` cannot be written: {str(p)!r} ({exc.strerror or exc})") from None
    return p


def _argument_arrays(weights, biases, activation, obs_mean, obs_scale, action, p_max_bar, period,
                     max_increment_bar, max_rate_bar_per_s=None) -> dict:
    """``save_policy``'s arguments under the file's keys (numbers as arrays, refused later by rule)."""
    for key, seq in (("weights", weights), ("biases", biases)):
        if isinstance(seq, (str, bytes, np.ndarray)) or not isinstance(seq, Sequence):
            raise DataError(f"save_policy: `{key}` must be a list of arrays, one per layer; got {type(seq).__name__}")
    if len(weights) != len(biases):
        raise DataError(f"save_policy: `biases` must have one array per layer ({len(weights)}); got {len(biases)}")
    arrays = {}
    for i, (w, b) in enumerate(zip(weights, biases)):
        arrays[f"w{i}"], arrays[f"b{i}"] = _as_array(w), _as_array(b)
    arrays.update(activation=np.array(activation) if isinstance(activation, str) else activation,
                  obs_names=np.array(OBS_NAMES), obs_mean=_as_array(obs_mean), obs_scale=_as_array(obs_scale),
                  action=np.array(action) if isinstance(action, str) else action, p_max_bar=_as_array(p_max_bar),
                  period=_as_array(period))
    if max_increment_bar is not None:
        arrays["max_increment_bar"] = _as_array(max_increment_bar)
    if max_rate_bar_per_s is not None:
        arrays["max_rate_bar_per_s"] = _as_array(max_rate_bar_per_s)
    return arrays


def _as_array(value):
    """``value`` as an ndarray when numpy can read it as one (anything else is refused by rule)."""
    try:
        return np.asarray(value)
    except (TypeError, ValueError):  # ragged lists: the rule that follows names the key
        return value


def load_policy(path) -> Policy:
    """Read and validate a policy file (``.npz``, ``allow_pickle=False``).

    Parameters
    ----------
    path : str or Path
        The file (written by :func:`save_policy` or by any code writing the same keys).

    Returns
    -------
    Policy

    Raises
    ------
    DataError
        The file cannot be read, is not an ``.npz``, is larger than
        :data:`MAX_FILE_BYTES` uncompressed, holds pickled objects, or breaks
        a rule of the file (a missing or unknown key, a wrong shape, a
        non-finite weight, other ``obs_names``, an unknown activation or
        action mode): the message names the key, its value and what is allowed.
    """
    p = _policy_path(path)
    return _parse(_read_npz(p), _Named(str(p), arguments=False))


def _policy_path(path) -> Path:
    """``path`` as a Path: a non-empty str or path-like."""
    if isinstance(path, os.PathLike):
        path = os.fspath(path)
    if not isinstance(path, str) or not path.strip():
        raise DataError(f"`policy` must be the path of a policy file (.npz); got {path!r}")
    return Path(path)


def _read_npz(p: Path) -> dict:
    """Every array of the ``.npz`` at ``p``, after checking its size; pickled content refused."""
    try:
        with zipfile.ZipFile(p) as z:
            size = sum(info.file_size for info in z.infolist())
    except OSError as exc:
        raise DataError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    except zipfile.BadZipFile:
        raise DataError(f"{p}: must be a policy file (.npz, a zip of arrays); got another kind of file") from None
    if size > MAX_FILE_BYTES:
        raise DataError(f"{p}: must hold at most {MAX_FILE_BYTES} bytes uncompressed (a policy of at most "
                        f"{MAX_WEIGHTS} weights); got {size}")
    out = {}
    with np.load(p, allow_pickle=False) as f:
        for key in f.files:
            try:
                out[key] = f[key]
            except ValueError as exc:  # object arrays need pickle: refused
                raise DataError(f"{p}: `{key}` must be a plain array (pickled objects are refused); "
                                f"got {exc}") from None
    return out


# -- the controller -----------------------------------------------------------------------------------------------
@lru_cache(maxsize=8)
def _params_layout(n_weights: int) -> Layout:
    """The parameter layout of a policy of ``n_weights`` numbers: :data:`HEADER` then ``w_0 ... w_(n-1)``."""
    return HEADER.concat(Layout(*(f"w_{i}" for i in range(n_weights))))


@dataclass(frozen=True)
class PolicyController(Controller):
    """A learned policy (weights from a ``.npz`` file) run as a controller; see the module docstring.

    Parameters
    ----------
    policy : str or Path
        The policy file (:func:`save_policy`); kept as a str.
    period : float or None
        Sampling period ``h``, s (> 0); None (default): the file's training
        period. The velocity feature and an increment are per period: a policy
        run at another period than it was trained at meets other dynamics.

    Notes
    -----
    ``PARAMS`` is built per instance (the weight count varies). ``period`` is
    resolved at construction: ``dataclasses.replace(ctl, policy=other)``
    keeps the first file's period unless ``period`` is given. There is no
    gain to scan and no closed-form equilibrium: the linearisation and the
    stability bounds refuse a policy (:meth:`equilibrium_state` raises).
    """

    policy: str
    period: float | None = None

    name: ClassVar[str] = "policy"
    STATE: ClassVar[Layout] = STATE
    LAW: ClassVar[str] = "mckibben.control.policy:policy_law"
    GAIN: ClassVar[str] = ""
    """No gain: a policy's behaviour is its weights."""
    continuous: ClassVar[bool] = False
    state_name: ClassVar[str] = "PolicyState"
    OPTIONS: ClassVar[dict] = {
        "policy": ("policy", "policy weights file, .npz (mckibben.control.policy.save_policy)"),
        "period": ("period", "sampling period h, s (> 0; a policy: default its file's training period)"),
    }

    def __post_init__(self) -> None:
        path = _policy_path(self.policy)
        net = load_policy(path)
        period = net.period if self.period is None else validate_positive("period", self.period, "s")
        object.__setattr__(self, "policy", str(path))
        object.__setattr__(self, "period", period)
        object.__setattr__(self, "_net", net)
        object.__setattr__(self, "_cp", np.concatenate([net.header(), net.flat()]))
        object.__setattr__(self, "PARAMS", _params_layout(net.n_weights))

    @property
    def net(self) -> Policy:
        """The loaded :class:`Policy` (weights, normalisation, action mode)."""
        return self._net

    def pack(self) -> np.ndarray:
        """Parameter array of :func:`policy_law` (layout ``PARAMS``: :data:`HEADER`, then the flat weights)."""
        return self._cp.copy()

    def initial_state(self, x0: float = 0.0) -> np.ndarray:
        """``x_prev = x0`` (m, so the first velocity is 0) and ``p_prev = 0`` Pa."""
        return STATE.pack(x_prev=float(x0), p_prev=0.0)

    def forward(self, obs) -> np.ndarray:
        """The action (bar) for observations of shape ``(..., 4)`` (m, m/s, m, Pa): :meth:`Policy.forward`."""
        return self._net.forward(obs)

    @property
    def command_scale_bar(self) -> float:
        """The pressure of the command ``u = 1``, bar (the file's ``p_max_bar``): the rig loop writes
        ``u * command_scale_bar`` and clips it to its ceiling, never rescales it."""
        return self.net.p_max_bar

    def check_command_scale(self, p_max_bar: float, what: str) -> None:
        """Refuse a command scale (``u = 1`` at ``p_max_bar`` bar, e.g. a converter's full scale) other than the file's.

        Raises
        ------
        ParameterError
            If ``p_max_bar`` differs from the policy's ``p_max_bar``: its
            commands in bar would be scaled to other pressures.
        """
        mine = self._net.p_max_bar
        if not math.isclose(float(p_max_bar), mine, rel_tol=1e-9):
            raise ParameterError(
                f"`policy` {self.policy}: its p_max_bar = {mine:g} bar must be {what}, {float(p_max_bar):g} bar "
                "(its command u = P / p_max_bar is a fraction of that full scale)")

    def equilibrium_state(self, x_d: float, u_d: float) -> np.ndarray:
        """Refused: a learned policy has no closed-form equilibrium state.

        Raises
        ------
        ParameterError
            Always: the linearisation and the stability bounds do not apply.
        """
        raise ParameterError(
            f"`controller` policy ({self.policy}) has no closed-form equilibrium state (the state that holds "
            f"u_d = {u_d:.4g} at x = x_d = {x_d:g}): a learned policy cannot be linearised or scanned for a gain")

    def with_gain(self, value: float, name: str | None = None):
        """Refused: a policy has no gain to set.

        Raises
        ------
        ParameterError
            Always (the policy's behaviour is its weights).
        """
        raise ParameterError(f"`gain` of controller policy must be a field with a gain; got {name or self.GAIN!r} "
                             "(a policy has no gain: its behaviour is its weights)")
