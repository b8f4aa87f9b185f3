"""replay_batch: each run is a Python loop over its plant's own compiled piece, alone or in a ragged batch."""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from mckibben.errors import ParameterError
from mckibben.experiments.joint_data import replay_log, replay_plant
from mckibben.models import load_joint_preset, load_preset
from mckibben.sim.counters import COUNTERS
from mckibben.sim.kernels import plant_kernels
from mckibben.sim.replay import PRESSURE_STATES, ReplayRun, replay_batch
from tests.helpers import section22

RAYON = load_preset("rayon")
LAAS = load_joint_preset("laas-elbow")
BAR = 1e5  # Pa
DIVERGED_AT = COUNTERS.index("diverged_at")


def _times(n, seed, drop=True):
    """``n`` samples at 100 Hz, a few rows dropped (the logs' non-uniform steps), s."""
    t = np.arange(n + n // 10) * 0.01
    keep = np.sort(np.random.default_rng(seed).choice(t.size, n, replace=False)) if drop else np.arange(n)
    return t[keep]


def _staircase(n, m, lo, hi, seed):
    """Commands held over random stretches of 20-60 samples: the logs' plateaus and steps."""
    rng = np.random.default_rng(seed)
    out = np.empty((n, m))
    k = 0
    while k < n:
        w = int(rng.integers(20, 60))
        out[k:k + w] = rng.uniform(lo, hi, m)
        k += w
    return out


def _python_replay(plant, t, cmd, x0, p0=None, names=("x",)):
    """The reference: the plant's compiled piece called sample by sample from Python."""
    kern = plant_kernels(plant)
    q = plant.pack()
    layout = plant.layouts()[1]
    st = plant.initial_state(float(np.clip(x0, plant.x_min, plant.x_max)))
    m = cmd.shape[1]
    for chamber, p in zip(PRESSURE_STATES[m], () if p0 is None else p0):
        for name in chamber:
            st[layout.index(name)] = p
    kern.start(q, st)
    if "tau_ext" in plant.layouts()[0]:
        q[plant.layouts()[0].index("tau_ext")] = 0.0
    steps = np.diff(t)
    hsub = float(np.max(steps)) / plant.substeps(float(np.max(steps)))
    cnt = np.zeros(COUNTERS.size, dtype=np.int64)
    out = np.full((len(names), t.size), np.nan)
    out[:, 0] = [st[layout.index(n)] for n in names]
    for k in range(t.size - 1):
        if m == 2:
            good = kern.advance_pressures(q, st, cmd[k, 0], cmd[k, 1], steps[k], hsub, cnt)
        else:
            good = kern.advance(q, st, cmd[k, 0], 0.0, steps[k], hsub, True, cnt)
        if not good:
            break
        out[:, k + 1] = [st[layout.index(n)] for n in names]
    return out, cnt


def _twin_run(seed, n=250, load=5.0, p0=None):
    t = _times(n, seed)
    return ReplayRun(RAYON.plant(load), t, _staircase(n, 1, 0.0, 1.0, seed), 0.0,
                     pressures0=None if p0 is None else np.array([p0]))


def _joint_run(seed, n=250, plant=None):
    t = _times(n, seed)
    cmd = _staircase(n, 2, 0.5 * BAR, 3.5 * BAR, seed)
    return ReplayRun(plant or LAAS.plant(), t, cmd, -0.3, pressures0=cmd[0])


@pytest.mark.parametrize("kind", ["twin", "twin-pressurised", "muscle", "joint"])
def test_a_run_is_the_python_loop_over_its_plants_piece(kind):
    if kind.startswith("twin"):
        run, names = _twin_run(4, p0=2.0 * BAR if kind == "twin-pressurised" else None), ("x", "v", "p", "pc")
    elif kind == "muscle":
        t = _times(250, 5)
        run, names = ReplayRun(section22("textile"), t, _staircase(250, 1, 0.0, 1.0, 5), 0.01), ("x", "v", "mode")
    else:
        run, names = _joint_run(6), ("x", "p1", "p2", "pc1", "pc2")
    got = replay_batch([run], outputs=names)
    want, cnt = _python_replay(run.plant, run.t, run.commands, run.x0, run.pressures0, names)
    for j, n in enumerate(names):
        assert_array_equal(got.outputs[n][0], want[j])
    assert_array_equal(got.counters[0, :DIVERGED_AT], cnt[:DIVERGED_AT])
    assert got.ok.tolist() == [True] and got.counters[0, DIVERGED_AT] == -1
    assert np.ptp(got.outputs["x"][0]) > 1e-3  # it moved: the commands were applied
    if kind == "twin-pressurised":
        assert got.outputs["p"][0][0] == got.outputs["pc"][0][0] == 2.0 * BAR


def test_replay_log_is_the_python_loop_over_advance_pressures():
    """The joint replay of a log: clipped start angle, the first recorded pressures, tau_ext = 0."""
    plant = replay_plant(LAAS.plant())
    n = 300
    cmd = _staircase(n, 2, 0.8, 3.2, 7)  # bar
    lo = plant.joint.theta_range[0]
    log = {"t_s": _times(n, 7), "p1_bar": cmd[:, 0], "p2_bar": cmd[:, 1], "theta_rad": np.full(n, lo - 0.2)}
    want, _ = _python_replay(plant, log["t_s"], cmd * BAR, lo - 0.2, cmd[0] * BAR)
    got = replay_log(log, plant)
    assert_array_equal(got, want[0])
    assert got[0] == lo and np.ptp(got) > 1e-3


def test_a_ragged_mixed_batch_equals_its_runs_one_at_a_time():
    ideal = replay_plant(LAAS.plant())
    runs = [_twin_run(1, n=120), _joint_run(2, n=260), _twin_run(3, n=300, load=8.0),
            ReplayRun(section22("textile"), _times(90, 4), _staircase(90, 1, 0.0, 1.0, 4), 0.0),
            _joint_run(5, n=150, plant=ideal), _twin_run(6, n=200, load=2.0)]
    batch = replay_batch(runs, outputs=("x", "v"))
    for i, r in enumerate(runs):
        alone = replay_batch([r], outputs=("x", "v"))
        for n in ("x", "v"):
            assert batch.outputs[n][i].shape == (r.t.size,)
            assert_array_equal(batch.outputs[n][i], alone.outputs[n][0])
        assert_array_equal(batch.counters[i], alone.counters[0])
    assert batch.ok.all()
    assert len({float(x[-1]) for x in batch.outputs["x"]}) == len(runs)


@pytest.mark.parametrize("make", [_twin_run, _joint_run])
def test_serial_and_parallel_give_the_same_bits(make):
    runs = [make(s, n=100 + 37 * s) for s in range(5)]
    one = replay_batch(runs, outputs=("x", "v"), parallel=False)
    many = replay_batch(runs, outputs=("x", "v"), parallel=True)
    for n in ("x", "v"):
        for a, b in zip(one.outputs[n], many.outputs[n]):
            assert_array_equal(a, b)
    assert_array_equal(one.counters, many.counters)


@pytest.mark.parametrize("make, huge", [(_twin_run, 1e308), (_joint_run, 1e308)])
def test_a_run_gone_non_finite_is_flagged_and_nan_after(make, huge):
    good, bad = make(1, n=120), make(2, n=120)
    cmd = bad.commands.copy()
    cmd[40] = huge  # finite, but no pressure survives it
    with pytest.raises(ParameterError, match="wrong unit"):  # ReplayRun refuses it ...
        ReplayRun(bad.plant, bad.t, cmd, bad.x0, bad.pressures0)
    object.__setattr__(bad, "commands", cmd)  # ... so set past the check: the kernel's own flag is tested here
    res = replay_batch([good, bad])
    x = res.outputs["x"][1]
    assert res.ok.tolist() == [True, False]
    k = int(res.counters[1, DIVERGED_AT])
    assert 40 < k <= 41 and np.all(np.isfinite(x[:k])) and np.all(np.isnan(x[k:]))
    assert_array_equal(res.outputs["x"][0], replay_batch([good]).outputs["x"][0])


def _bad(field):
    t = np.arange(50) * 0.01
    u = np.full((50, 1), 0.5)
    twin = RAYON.plant(5.0)
    cases = {
        "t": dict(plant=twin, t=t[::-1], commands=u, x0=0.0),
        "commands": dict(plant=twin, t=t, commands=u[:40], x0=0.0),
        "commands-m": dict(plant=twin, t=t, commands=np.full((50, 2), 0.5), x0=0.0),
        "commands-nan": dict(plant=twin, t=t, commands=np.where(t[:, None] > 0.2, np.nan, u), x0=0.0),
        "x0": dict(plant=twin, t=t, commands=u, x0=np.nan),
        "pressures0": dict(plant=section22("textile"), t=t, commands=u, x0=0.0, pressures0=[1e5]),
        "plant": dict(plant="rayon", t=t, commands=u, x0=0.0),
    }
    return cases[field]


@pytest.mark.parametrize("field", ["t", "commands", "commands-m", "commands-nan", "x0", "pressures0", "plant"])
def test_bad_runs_are_refused_naming_the_argument(field):
    with pytest.raises(ParameterError, match=f"`{field.split('-')[0]}`"):
        ReplayRun(**_bad(field))


@pytest.mark.parametrize("kw, name", [(dict(runs=[]), "runs"), (dict(runs=[1]), "runs\\[0\\]"),
                                      (dict(outputs=("p1",)), "outputs"), (dict(parallel=1), "parallel")])
def test_bad_batch_arguments_are_refused_naming_them(kw, name):
    args = {"runs": [_twin_run(0, n=30)], **kw}
    with pytest.raises(ParameterError, match=f"`{name}`"):
        replay_batch(args.pop("runs"), **args)


def test_commands_in_another_unit_and_a_plant_too_stiff_to_replay_are_refused():
    """Pa given as the twin's u, kPa-sized joint commands, start pressures beyond 100 bar; a joint with a tiny
    inertia (millions of RK4 substeps per sample) is refused, not left running for minutes."""
    from mckibben.analysis.calibration import ModelSpec
    from mckibben.errors import SimulationError
    from mckibben.sim.replay import MAX_REPLAY_STEPS, ReplayRun, replay_steps

    t = np.arange(200) * 0.01
    twin = ModelSpec.from_preset("rayon", "muscle").plant()
    with pytest.raises(ParameterError, match=r"`commands` must be the plant's u.*got 300000 at \(0, 0\): wrong unit"):
        ReplayRun(twin, t, np.full((200, 1), 3e5), 0.0)
    joint = ModelSpec.from_preset("laas-elbow", "joint").plant()
    with pytest.raises(ParameterError, match=r"`commands` must be pressure commands, Pa"):
        ReplayRun(joint, t, np.full((200, 2), 2e5) * 1e3, 0.0)
    with pytest.raises(ParameterError, match=r"`pressures0` must be start pressures, Pa"):
        ReplayRun(joint, t, np.full((200, 2), 2e5), 0.0, pressures0=np.array([1e12, 2e5]))
    stiff = ModelSpec.from_preset("laas-elbow", "joint").with_values({"inertia": 1e-9}).plant()
    assert replay_steps(stiff, t) > MAX_REPLAY_STEPS > replay_steps(joint, t) * 1000
    with pytest.raises(SimulationError, match="too stiff to replay"):
        ReplayRun(stiff, t, np.full((200, 2), 2e5), 0.0)
