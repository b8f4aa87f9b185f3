"""The policy controller: its file's rules, its compiled law against numpy, and linear policies as PID/integral."""

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

import mckibben as mk
from mckibben.analysis import stability as st
from mckibben.control import IntegralController, PIDController, check_controller
from mckibben.control.policy import (
    HEADER, MAX_WEIGHTS, Policy, PolicyController, load_policy, policy_law, save_policy,
)
from mckibben.errors import DataError, ParameterError
from tests.control.policy_files import P_MAX_BAR, linear_policy, mlp_policy
from tests.helpers import section22

BAR = 1.0e5  # Pa per bar, written out here: the test does not borrow the module's constant


def _policies(tmp_path):
    """A linear and a two-layer tanh policy in each action mode, plus a relu one."""
    return {
        "linear-pressure": linear_policy(tmp_path / "lp.npz", k=60.0),
        "linear-increment": linear_policy(tmp_path / "li.npz", k=40.0, action="increment"),
        "tanh-pressure": mlp_policy(tmp_path / "tp.npz", widths=(16, 8), seed=1),
        "tanh-increment": mlp_policy(tmp_path / "ti.npz", widths=(16, 8), seed=2, action="increment"),
        "relu-pressure": mlp_policy(tmp_path / "rp.npz", widths=(32,), seed=3, activation="relu"),
    }


KINDS = ("linear-pressure", "linear-increment", "tanh-pressure", "tanh-increment", "relu-pressure")


@pytest.mark.parametrize("kind", KINDS)
def test_check_controller_passes(kind, tmp_path):
    ctl = PolicyController(_policies(tmp_path)[kind])
    assert check_controller(ctl, seed=5) is None
    assert ctl.PARAMS.size == HEADER.size + ctl.net.n_weights  # the per-instance layout: header + w_0 ... w_(n-1)
    assert ctl.PARAMS.names[HEADER.size:][-1] == f"w_{ctl.net.n_weights - 1}"


def _by_hand(net, obs):
    """The network written out with explicit sums (independent of Policy.forward's matrix products)."""
    h = [(obs[j] - net.obs_mean[j]) / net.obs_scale[j] for j in range(4)]
    for i, (w, b) in enumerate(zip(net.weights, net.biases)):
        s = [sum(w[r, c] * h[c] for c in range(len(h))) + b[r] for r in range(w.shape[0])]
        last = i == len(net.weights) - 1
        h = s if last else [{"tanh": math.tanh, "relu": lambda v: max(v, 0.0), "identity": lambda v: v}
                            [net.activation](v) for v in s]
    return h[0]


@pytest.mark.parametrize("kind", ("tanh-pressure", "relu-pressure"))
def test_forward_is_the_network_and_is_vectorised(kind, tmp_path):
    net = load_policy(_policies(tmp_path)[kind])
    rng = np.random.default_rng(0)
    obs = np.column_stack([rng.uniform(0, 0.1, 12), rng.normal(0, 0.3, 12), rng.uniform(0, 0.1, 12),
                           rng.uniform(0, 5e5, 12)])
    a = net.forward(obs)
    assert a.shape == (12,)
    np.testing.assert_allclose(a, [_by_hand(net, o) for o in obs], rtol=1e-12, atol=1e-12)
    assert net.forward(obs.reshape(3, 4, 4)).shape == (3, 4)
    with pytest.raises(ParameterError, match=r"`obs` must have shape \(\.\.\., 4\)"):
        net.forward(np.zeros(3))


def test_a_linear_policy_is_its_gain_times_the_error(tmp_path):
    ctl = PolicyController(linear_policy(tmp_path / "p.npz", k=60.0))
    obs = np.array([[0.03, 0.4, 0.07, 2e5], [0.09, -1.0, 0.02, 0.0]])
    np.testing.assert_allclose(ctl.forward(obs), 60.0 * (obs[:, 2] - obs[:, 0]), rtol=1e-14)


def _replay(net, xs, refs, x0, h):
    """The controller's recursion in numpy: features, forward, action mode, clip (module docstring)."""
    x_prev, p_prev, us, states = x0, 0.0, [], []
    for x, r in zip(xs, refs):
        a = float(net.forward(np.array([x, (x - x_prev) / h, r, p_prev])))
        if net.action == "pressure":
            p = min(max(a, 0.0), net.p_max_bar)
        else:
            d = net.max_increment_bar
            p = min(max(p_prev / BAR + min(max(a, -d), d), 0.0), net.p_max_bar)
        us.append(p / net.p_max_bar)
        x_prev, p_prev = x, p * BAR
        states.append((x_prev, p_prev))
    return np.array(us), np.array(states)


@pytest.mark.parametrize("kind", KINDS)
def test_the_compiled_law_is_forward_and_the_action_mode(kind, tmp_path):
    ctl = PolicyController(_policies(tmp_path)[kind])
    rng = np.random.default_rng(7)
    xs, refs = rng.uniform(-0.01, 0.11, 400), np.repeat(rng.uniform(0.0, 0.1, 20), 20)
    h, x0 = ctl.period, 0.03
    cp, cs = ctl.pack(), ctl.initial_state(x0)
    us, states = [], []
    for x, r in zip(xs, refs):
        us.append(policy_law(cp, cs, r, x, h))
        states.append(cs.copy())
    want_u, want_states = _replay(ctl.net, xs, refs, x0, h)
    np.testing.assert_allclose(us, want_u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array(states)[:, 0], want_states[:, 0], rtol=0, atol=0)  # x_prev is x
    np.testing.assert_allclose(np.array(states)[:, 1] / BAR, want_states[:, 1] / BAR, rtol=0, atol=1e-12)
    u = np.array(us)
    assert np.any(u == 0.0) and np.any((u > 0.0) & (u < 1.0))  # the sequence reaches the clip and its inside


def test_increment_mode_clips_the_step_and_a_nan_action_is_a_fault(tmp_path):
    ctl = PolicyController(mlp_policy(tmp_path / "ti.npz", widths=(8,), action="increment", max_increment_bar=0.05))
    cp, cs = ctl.pack(), ctl.initial_state(0.0)
    p = []
    for k in range(60):
        policy_law(cp, cs, 0.09, 0.0, ctl.period)
        p.append(cs[1] / BAR)
    steps = np.abs(np.diff([0.0, *p]))
    assert np.all(steps <= 0.05 + 1e-12) and steps.max() == pytest.approx(0.05)  # and the bound binds
    # Identity layers of 1e300 weights: the second layer overflows to (inf, -inf), the last adds them: NaN.
    path = save_policy(tmp_path / "nan.npz", [np.full((2, 4), 1e300), np.array([[1e300, 1e300], [-1e300, -1e300]]),
                                              np.ones((1, 2))],
                       [np.zeros(2), np.zeros(2), np.zeros(1)], activation="identity", obs_mean=np.zeros(4),
                       obs_scale=np.ones(4), action="pressure", p_max_bar=P_MAX_BAR, period=0.01)
    nan = PolicyController(path)
    cs = nan.initial_state(0.0)
    cs[1] = 3.0 * BAR
    with np.errstate(over="ignore", invalid="ignore"):
        assert math.isnan(float(nan.forward([0.05, 0.0, 0.05, 3e5])))
    before = cs.copy()
    assert math.isnan(policy_law(nan.pack(), cs, 0.05, 0.05, 0.01))
    assert np.array_equal(cs, before)  # the state is kept: the caller stops


def _two_runs(plant, a, b, ref, t_end=4.0):
    ra, rb = mk.simulate(plant, a, ref, t_end=t_end), mk.simulate(plant, b, ref, t_end=t_end)
    return ra, rb


PLANTS = {
    "viscous": (lambda: mk.MusclePlant.from_ratios(friction="viscous"), mk.Step(0.07)),
    "twin": (lambda: mk.load_preset("rayon").plant(5.0), mk.StepSequence((0.0, 1.0), (0.02, 0.06))),
}


@pytest.mark.parametrize("plant_name", PLANTS)
@pytest.mark.parametrize("k", (40.0, 400.0))  # 400 bar/m saturates the command on the way up
def test_a_linear_pressure_policy_runs_as_the_proportional_law(plant_name, k, tmp_path):
    make, ref = PLANTS[plant_name]
    h = 0.01
    pol = PolicyController(linear_policy(tmp_path / "p.npz", k=k, period=h))
    pid = PIDController(k_p=k / P_MAX_BAR, k_i=0.0, k_d=0.0, t_f=0.0, lag=0.0, period=h)
    a, b = _two_runs(make(), pol, pid, ref)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)
    assert a.x.max() > 0.03 and (a.u.max() == 1.0) == (k == 400.0)


@pytest.mark.parametrize("plant_name", PLANTS)
def test_a_linear_increment_policy_runs_as_the_integral_law(plant_name, tmp_path):
    make, ref = PLANTS[plant_name]
    h, k = 0.01, 41.9  # bar/(m s): the rayon preset's tuned integral gain
    pol = PolicyController(linear_policy(tmp_path / "i.npz", k=k, action="increment", period=h))
    ic = IntegralController(k_i=k / P_MAX_BAR, lag=0.0, anti_windup=True, period=h)
    a, b = _two_runs(make(), pol, ic, ref)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)
    target = ref.value(4.0)
    assert abs(a.x[-1] - target) < 2e-3  # integral action: it reaches the target
    np.testing.assert_allclose(a.states["p_prev"] / BAR, a.u * P_MAX_BAR, atol=1e-9)  # its state is its command


# -- the controller's fields ---------------------------------------------------------------------------------
def test_period_defaults_to_the_file_and_is_validated(tmp_path):
    path = linear_policy(tmp_path / "p.npz", period=0.005)
    assert PolicyController(path).period == 0.005
    assert PolicyController(path, period=0.002).period == 0.002
    for bad in (math.nan, 0.0, -0.01):
        with pytest.raises(ParameterError, match=r"`period` must"):
            PolicyController(path, period=bad)
    ctl = PolicyController(Path(path))
    assert ctl.policy == str(path) and isinstance(ctl.policy, str)  # a Path is kept as text (JSON, CLI)
    assert dataclasses.replace(ctl, period=0.01).period == 0.01
    assert PolicyController.PARAMS.size == 0 and ctl.PARAMS.size > 0  # per instance, not per class


@pytest.mark.parametrize("bad", ("", "   ", 3.0, None))
def test_a_policy_that_is_no_path_is_refused(bad):
    with pytest.raises(DataError, match=r"`policy` must be the path of a policy file \(.npz\); got"):
        PolicyController(bad)


def test_the_command_scale_must_be_the_files(tmp_path):
    ctl = PolicyController(linear_policy(tmp_path / "p.npz"))
    ctl.check_command_scale(P_MAX_BAR, "the converter")
    with pytest.raises(ParameterError, match=r"p_max_bar = 5 bar must be the converter, 6 bar"):
        ctl.check_command_scale(6.0, "the converter")


def test_a_policy_cannot_be_linearised_or_scanned(tmp_path):
    ctl = PolicyController(linear_policy(tmp_path / "p.npz"))
    with pytest.raises(ParameterError, match=r"policy .* has no closed-form equilibrium state"):
        st.linearise(section22("viscous"), ctl, 0.07)
    with pytest.raises(ParameterError, match=r"a policy has no gain"):
        ctl.with_gain(2.0)


# -- the file ------------------------------------------------------------------------------------------------
def test_save_and_load_round_trip(tmp_path):
    path = mlp_policy(tmp_path / "deep" / "t.npz", widths=(8, 8, 4), action="increment")
    assert path == tmp_path / "deep" / "t.npz" and path.is_file()  # exactly this name, its folder made
    with np.load(path, allow_pickle=False) as f:
        assert set(f.files) == {"w0", "b0", "w1", "b1", "w2", "b2", "w3", "b3", "activation", "obs_names",
                                "obs_mean", "obs_scale", "action", "p_max_bar", "max_increment_bar", "period"}
        assert f["obs_names"].tolist() == ["x", "v", "x_ref", "p_cmd"] and str(f["activation"]) == "tanh"
    net = load_policy(path)
    assert net.widths == (4, 8, 8, 4, 1) and net.action == "increment" and net.max_increment_bar == 0.2
    again = load_policy(save_policy(tmp_path / "again.npz", list(net.weights), list(net.biases),
                                    activation=net.activation, obs_mean=net.obs_mean, obs_scale=net.obs_scale,
                                    action=net.action, p_max_bar=net.p_max_bar, period=net.period,
                                    max_increment_bar=net.max_increment_bar))
    obs = np.random.default_rng(1).uniform(0, 1, (5, 4))
    assert np.array_equal(again.forward(obs), net.forward(obs))


def _good(tmp_path, **kw) -> dict:
    return dict(load_policy(mlp_policy(tmp_path / "good.npz", widths=(16,), **kw)).arrays())


def _write(tmp_path, arrays) -> Path:
    """The arrays as an .npz (np.savez pickles an object array: what load_policy must refuse)."""
    path = tmp_path / "bad.npz"
    with path.open("wb") as f:
        np.savez(f, **arrays)
    return path


def _refused(path, match):
    with pytest.raises(DataError, match=re.escape(str(path)) + ": " + match):
        load_policy(path)


@pytest.mark.parametrize("key", ("w0", "b1", "activation", "obs_names", "obs_mean", "obs_scale", "action",
                                 "p_max_bar", "period"))
def test_a_missing_key_is_named(key, tmp_path):
    arrays = _good(tmp_path)
    del arrays[key]
    _refused(_write(tmp_path, arrays), f"`{key}` must be present")


def _edit(arrays, **changes):
    arrays = dict(arrays)
    for k, v in changes.items():
        if v is None:
            arrays.pop(k, None)
        else:
            arrays[k] = v
    return arrays


BAD = {
    "unknown key": (dict(gamma=np.array(0.9)), r"`gamma` must not be there: a policy file holds w<i>, b<i>"),
    "first layer not 4 inputs": (dict(w0=np.zeros((16, 3))), r"`w0` must have shape \(n_out, 4\) with 1 <= n_out "
                                 r"<= 256; got shape \(16, 3\)"),
    "last layer not 1 output": (dict(w1=np.zeros((2, 16))), r"`w1` must have shape \(1, 16\) \(the last layer gives "
                                r"one action\); got shape \(2, 16\)"),
    "chain broken": (dict(w1=np.zeros((1, 15))), r"`w1` must have shape \(1, 16\)"),
    "bias shape": (dict(b0=np.zeros(15)), r"`b0` must have shape \(16,\); got shape \(15,\)"),
    "wider than 256": (dict(w0=np.zeros((257, 4)), b0=np.zeros(257), w1=np.zeros((1, 257))),
                       r"`w0` must have shape \(n_out, 4\) with 1 <= n_out <= 256; got shape \(257, 4\)"),
    "non-finite weight": (dict(w1=np.array([[np.nan] + [0.0] * 15])), r"`w1` must be finite; got 1 non-finite"),
    "infinite bias": (dict(b0=np.full(16, np.inf)), r"`b0` must be finite; got 16 non-finite"),
    "text weights": (dict(w0=np.full((16, 4), "1")), r"`w0` must be an array of real numbers; got str"),
    "obs_names other": (dict(obs_names=np.array(["x", "v", "x_ref", "p"])),
                        r"`obs_names` must be exactly \['x', 'v', 'x_ref', 'p_cmd'\] \(MuscleLift-v0's observation\); "
                        r"got \['x', 'v', 'x_ref', 'p'\]"),
    "obs_names order": (dict(obs_names=np.array(["v", "x", "x_ref", "p_cmd"])), r"`obs_names` must be exactly"),
    "obs_mean length": (dict(obs_mean=np.zeros(3)), r"`obs_mean` must have shape \(4,\)"),
    "obs_scale zero": (dict(obs_scale=np.array([1.0, 0.0, 1.0, 1.0])), r"`obs_scale` must be > 0 in every entry"),
    "activation": (dict(activation=np.array("sigmoid")),
                   r"`activation` must be one of 'tanh', 'relu', 'identity'; got 'sigmoid'"),
    "action": (dict(action=np.array("torque")), r"`action` must be one of 'pressure', 'increment'; got 'torque'"),
    "p_max_bar zero": (dict(p_max_bar=np.array(0.0)), r"`p_max_bar` must be > 0 bar; got 0"),
    "p_max_bar vector": (dict(p_max_bar=np.array([5.0, 5.0])), r"`p_max_bar` must be one number \(a 0-d array\)"),
    "period negative": (dict(period=np.array(-0.01)), r"`period` must be > 0 s; got -0.01"),
    "increment without its bound": (dict(action=np.array("increment"), max_increment_bar=None),
                                    r"`max_increment_bar` must be present for action 'increment'"),
    "increment bound zero": (dict(action=np.array("increment"), max_increment_bar=np.array(0.0)),
                             r"`max_increment_bar` must be > 0 bar; got 0"),
}


@pytest.mark.parametrize("case", BAD)
def test_each_rule_of_the_file_is_refused_by_key(case, tmp_path):
    changes, match = BAD[case]
    _refused(_write(tmp_path, _edit(_good(tmp_path), **changes)), match)


def _deep(widths):
    sizes = (4, *widths, 1)
    arrays = {}
    for i, (n_in, n_out) in enumerate(zip(sizes, sizes[1:])):
        arrays[f"w{i}"], arrays[f"b{i}"] = np.zeros((n_out, n_in)), np.zeros(n_out)
    return arrays


def test_too_many_layers_or_weights_are_refused(tmp_path):
    base = {k: v for k, v in _good(tmp_path).items() if k[0] not in "wb"}
    _refused(_write(tmp_path, {**base, **_deep((8, 8, 8, 8))}), r"`w4` must not exist: a policy has at most 4 layers")
    n = 4 * 256 + 256 + 256 * 256 + 256 + 256 * 256  # past MAX_WEIGHTS at the third layer
    assert n > MAX_WEIGHTS
    _refused(_write(tmp_path, {**base, **_deep((256, 256, 256))}),
             rf"`w2` must keep the policy within {MAX_WEIGHTS} weights and biases; got {n + 256} so far")


def test_pickled_content_is_refused(tmp_path):
    arrays = _edit(_good(tmp_path), obs_names=np.array(["x", "v", "x_ref", "p_cmd"], dtype=object))
    _refused(_write(tmp_path, arrays), r"`obs_names` must be a plain array \(pickled objects")


def test_a_file_that_is_not_a_policy_is_refused(tmp_path):
    text = tmp_path / "weights.npz"
    text.write_text("not a zip")
    _refused(text, r"must be a policy file \(.npz, a zip of arrays\); got another kind of file")
    _refused(tmp_path / "missing.npz", r"cannot be read")
    bomb = tmp_path / "bomb.npz"
    np.savez_compressed(bomb, w0=np.zeros(3_000_000))  # 24 MB of zeros in a few kB
    assert bomb.stat().st_size < 100_000
    _refused(bomb, r"must hold at most \d+ bytes uncompressed \(a policy of at most 100000 weights\); got 24")


def test_save_policy_names_its_arguments_and_writes_nothing_it_refuses(tmp_path):
    ok = dict(activation="tanh", obs_mean=np.zeros(4), obs_scale=np.ones(4), action="pressure", p_max_bar=5.0,
              period=0.01)
    w, b = [np.zeros((8, 4)), np.zeros((1, 8))], [np.zeros(8), np.zeros(1)]
    path = tmp_path / "p.npz"
    cases = [
        ((np.zeros((1, 4)), [np.zeros(1)]), ok, r"save_policy: `weights` must be a list of arrays, one per layer"),
        ((w, b[:1]), ok, r"save_policy: `biases` must have one array per layer \(2\); got 1"),
        ((w[:1] + [np.zeros((1, 7))], b), ok, r"save_policy: `weights\[1\]` must have shape \(1, 8\)"),
        ((w, [np.zeros(8), np.zeros(2)]), ok, r"save_policy: `biases\[1\]` must have shape \(1,\)"),
        ((w, b), {**ok, "activation": "softplus"}, r"save_policy: `activation` must be one of"),
        ((w, b), {**ok, "action": "increment"}, r"save_policy: `max_increment_bar` must be present"),
        ((w, b), {**ok, "period": math.inf}, r"save_policy: `period` must be finite"),
        (([[[1, 2], [3]]], b[:1]), ok, r"save_policy: `weights\[0\]` must be an array of real numbers"),
    ]
    for (ws, bs), kw, match in cases:
        with pytest.raises(DataError, match=match):
            save_policy(path, ws, bs, **kw)
        assert not path.exists()
    assert isinstance(load_policy(save_policy(path, w, b, **ok)), Policy)


def test_policies_of_different_sizes_share_one_batch(tmp_path):
    from mckibben.sim import simulate_batch
    from tests.control.policy_files import linear_policy, mlp_policy

    # the law of tests/sim/test_plugins.py's batch checks: the same compiled batch kernel serves both
    plant = mk.MusclePlant.from_ratios(friction="textile")
    small = PolicyController(str(linear_policy(tmp_path / "a.npz", k=60.0)))
    big = PolicyController(str(mlp_policy(tmp_path / "b.npz", widths=(8,))))
    batch = simulate_batch([plant, plant], [small, big], reference=mk.Step(0.05), t_end=0.5, dt=1e-3)
    for i, ctl in enumerate((small, big)):
        one = mk.simulate(plant, ctl, mk.Step(0.05), t_end=0.5, dt=1e-3)
        assert batch.table["final_x_m"][i] == pytest.approx(float(np.asarray(one.x)[-1]), abs=1e-12)
