"""Small policy files for the tests: the registry's `policy` needs a file where the others need nothing."""

from pathlib import Path

import numpy as np

from mckibben.control.policy import save_policy

P_MAX_BAR = 5.0
"""The command scale of the test policies, bar (the rayon converter's full scale)."""


def linear_policy(path, *, k=50.0, action="pressure", period=1e-3, p_max_bar=P_MAX_BAR, max_increment_bar=None):
    """Write a linear policy and return its path.

    ``action="pressure"``: ``a = k (x_ref - x)`` bar (``k`` in bar/m), a
    proportional law. ``action="increment"``: ``a = k h (x_ref - x)`` bar per
    period ``h`` (``k`` in bar/(m s)), an integral law; ``max_increment_bar``
    defaults to a bound that never binds for errors under 1 m.
    """
    gain = k if action == "pressure" else k * period
    if action == "increment" and max_increment_bar is None:
        max_increment_bar = 10.0 * abs(gain) + 1.0
    return save_policy(Path(path), [np.array([[-gain, 0.0, gain, 0.0]])], [np.zeros(1)], activation="identity",
                       obs_mean=np.zeros(4), obs_scale=np.ones(4), action=action, p_max_bar=p_max_bar,
                       period=period, max_increment_bar=max_increment_bar)


def mlp_policy(path, *, seed=0, widths=(16,), activation="tanh", action="pressure", period=1e-3,
               p_max_bar=P_MAX_BAR, max_increment_bar=0.2, max_rate_bar_per_s=None, bias=0.1):
    """Write a random MLP policy 4 -> widths -> 1 with a sensible normalisation and return its path."""
    rng = np.random.default_rng(seed)
    sizes = (4, *widths, 1)
    weights = [rng.normal(scale=1.0 / np.sqrt(n_in), size=(n_out, n_in)) for n_in, n_out in zip(sizes, sizes[1:])]
    biases = [rng.normal(scale=bias, size=n_out) for n_out in sizes[1:]]
    return save_policy(Path(path), weights, biases, activation=activation,
                       obs_mean=[0.05, 0.0, 0.05, 1.0e5], obs_scale=[0.03, 0.2, 0.03, 1.0e5], action=action,
                       p_max_bar=p_max_bar, period=period,
                       max_increment_bar=max_increment_bar if action == "increment" else None,
                       max_rate_bar_per_s=max_rate_bar_per_s)


def registry_params(name, directory):
    """The fields a registered controller needs beyond its defaults for the shared tests: a file for `policy`."""
    if name != "policy":
        return {}
    return {"policy": str(linear_policy(Path(directory) / "registry-policy.npz"))}
