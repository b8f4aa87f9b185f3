"""The sensor chain (noise, resolution, dead time) in the one driver, and the batch engine's traces, external
force and sensors: each against simulate() or an independent replay of the loop."""

import math

import numpy as np
import pytest
from numpy.testing import assert_array_equal

import mckibben as mk
from mckibben.control.pid import pid_law
from mckibben.errors import ParameterError
from mckibben.models.presets import load_preset
from mckibben.sim import Sensor, simulate_batch
from mckibben.sim.kernels import driver_for
from mckibben.sim.sensing import SENSOR
from tests.helpers import section22
from tests.joint_plants import joint_plant

RAYON = load_preset("rayon")
STEPS = mk.StepSequence((0.0, 1.0), (0.02, 0.06))  # m
DT = 1e-3  # s


def _hand(t):
    """An operator's hand: 5 N upward on the load from 1.5 s to 2 s (N)."""
    return np.where((t > 1.5) & (t < 2.0), 5.0, 0.0)


def _pi(period=5e-3, **kw):
    return mk.PIController(**{"k_p": 5.0, "k_i": 20.0, "lag": 0.0, "period": period, **kw})


def _joint_integral(plant, period=2e-3):
    return mk.IntegralController(k_i=plant.controller_gain(6.0 * 1e5), lag=0.0, period=period)


# --- the Sensor record ---------------------------------------------------------------------------------


def test_sensor_packs_its_fields_by_layout():
    s = Sensor(noise=2e-4, quantum=1e-5, delay=0.02, seed=12345)
    got = SENSOR.unpack(s.pack(1e-3))
    assert got == {"noise": 2e-4, "quantum": 1e-5, "delay_steps": 20.0, "key": 12345.0}
    assert SENSOR.unpack(Sensor().pack(1e-3)) == dict.fromkeys(SENSOR.names, 0.0)
    assert SENSOR.unpack(Sensor(seed=2**53 - 1).pack(1e-3))["key"] == float(2**53 - 1)
    assert Sensor().idle and Sensor(seed=3).idle and not Sensor(delay=0.001).idle


@pytest.mark.parametrize("field, value", [
    ("noise", -1e-3), ("noise", math.nan), ("quantum", -1.0), ("quantum", math.inf), ("delay", -0.01),
    ("delay", "0.02"),
])
def test_sensor_refuses_a_bad_field_by_name(field, value):
    with pytest.raises(ParameterError, match=f"`{field}` must"):
        Sensor(**{field: value})


@pytest.mark.parametrize("seed", [-1, 2**53, 1.5, True, "1"])
def test_sensor_refuses_a_seed_outside_the_counter_keys(seed):
    with pytest.raises(ParameterError, match=r"`seed` must be an integer in \[0, 2\*\*53\)"):
        Sensor(seed=seed)


def test_pack_refuses_a_delay_of_no_whole_number_of_steps():
    with pytest.raises(ParameterError, match=r"`delay` must be a whole number of output steps dt = 0.001 s; got 0.0015 s"):
        Sensor(delay=0.0015).pack(1e-3)
    assert SENSOR.unpack(Sensor(delay=0.3).pack(0.1))["delay_steps"] == 3.0  # 0.3 / 0.1 is 2.9999999999999996


# --- the reading: noise and resolution ----------------------------------------------------------------------


def _reader():
    """The driver's ``read_position`` for the muscle plant (whose ``measure`` is the true ``x``), a state at 3 cm."""
    plant = section22("textile")
    ps = plant.initial_state(0.03)
    return driver_for(plant, _pi()).read_position, plant.pack(), ps, 0.03


def _readings(sensor, ks):
    read, pp, ps, _ = _reader()
    sense = sensor.pack(DT)
    return np.array([read(pp, ps, sense, k) for k in ks])


def test_noise_has_the_sensor_s_moments_and_is_white():
    n, sigma = 100_000, 1e-3
    d = _readings(Sensor(noise=sigma, seed=11), range(n)) - 0.03
    assert abs(d.mean()) < 4 * sigma / math.sqrt(n)
    assert abs(d.std() - sigma) < 4 * sigma / math.sqrt(2 * n)
    assert abs(np.corrcoef(d[:-1], d[1:])[0, 1]) < 4 / math.sqrt(n)
    assert abs(np.mean(d**4) / sigma**4 - 3.0) < 4 * math.sqrt(96 / n)  # a normal's kurtosis (var of m4/s^4: 96/n)


def test_noise_is_a_function_of_seed_and_step():
    ks = range(200)
    a, b = _readings(Sensor(noise=1e-3, seed=5), ks), _readings(Sensor(noise=1e-3, seed=5), ks)
    assert_array_equal(a, b)
    other = _readings(Sensor(noise=1e-3, seed=6), ks)
    assert np.all(a != other)
    assert len(set(a.tolist())) == 200  # each step its own draw
    assert np.all(_readings(Sensor(seed=5), ks) == 0.03)  # no noise: the plant's reading itself


def test_resolution_rounds_the_noisy_reading_to_the_grid():
    q, ks = 1e-4, range(2000)
    noisy = _readings(Sensor(noise=3e-4, seed=2), ks)
    got = _readings(Sensor(noise=3e-4, quantum=q, seed=2), ks)
    steps = got / q
    assert np.all(np.abs(steps - np.round(steps)) < 1e-9)
    assert np.all(np.abs(got - noisy) <= q / 2 * (1 + 1e-9))
    assert len(np.unique(np.round(steps))) > 5  # the noise spans several grid steps
    exact = _readings(Sensor(quantum=0.007), [0])
    assert exact[0] == pytest.approx(0.028, abs=1e-15)  # 0.03 to the nearest 7 mm


# --- the dead time: an independent replay of the sampled loop -------------------------------------------------


def _replay_held(res, plant, ctl, sensor, per):
    """The command the PI law holds after each sampling instant, recomputed from the recorded states: the law
    (compiled, called from Python) on the controller state before step k and the sensor's reading of the plant
    state before it."""
    read = driver_for(plant, ctl).read_position
    pp, cp, sense = plant.pack(), ctl.pack(), sensor.pack(DT)
    names = ctl.STATE.names
    n = res.t.size - 1
    held = np.empty(n)
    s_names = plant.layouts()[1].names
    for k in range(n):
        if k % per == 0:
            ps = np.array([res.states[nm][k] for nm in s_names])
            cs = np.array([res.states[nm][k] for nm in names])
            h = pid_law(cp, cs, float(res.x_ref[k]), read(pp, ps, sense, k), ctl.period)
        held[k] = h
    return held


@pytest.mark.parametrize("delay_steps", [3, 10])
def test_the_plant_gets_the_command_held_delay_steps_before(delay_steps):
    plant, ctl, per = section22("textile"), _pi(period=5e-3), 5
    sensor = Sensor(noise=2e-4, delay=delay_steps * DT, seed=9)
    r = mk.simulate(plant, ctl, STEPS, t_end=2.0, sensor=sensor)
    held = _replay_held(r, plant, ctl, sensor, per)
    D = delay_steps
    expected = np.concatenate(([0.0], np.full(D, held[0]), held[: held.size - D]))
    assert_array_equal(r.u, expected)
    assert len(np.unique(held)) > 50  # the command moves: a shift off by one step would show
    undelayed = mk.simulate(plant, ctl, STEPS, t_end=2.0, sensor=Sensor(noise=2e-4, seed=9))
    assert_array_equal(undelayed.u[1:], _replay_held(undelayed, plant, ctl, Sensor(noise=2e-4, seed=9), per))
    assert np.max(np.abs(r.x - undelayed.x)) > 1e-4


# --- simulate: the idle sensor, the refusals --------------------------------------------------------------


def _same_run(a, b):
    assert_array_equal(a.x, b.x)
    assert_array_equal(a.u, b.u)
    for name in a.states:
        assert_array_equal(a.states[name], b.states[name])


def test_an_idle_sensor_changes_nothing():
    plant, ctl = RAYON.plant(2.0), mk.PressureController.from_preset(RAYON)
    base = mk.simulate(plant, ctl, STEPS, t_end=2.5, external_force=_hand)
    for s in (Sensor(), Sensor(seed=77)):
        _same_run(mk.simulate(plant, ctl, STEPS, t_end=2.5, external_force=_hand, sensor=s), base)
    b0 = simulate_batch([plant], [ctl], reference=STEPS, t_end=2.5, external_force=_hand, traces=("x",))
    b1 = simulate_batch([plant], [ctl], reference=STEPS, t_end=2.5, external_force=_hand, traces=("x",),
                        sensor=Sensor(seed=77))
    assert_array_equal(b0.traces["x"], b1.traces["x"])
    for name in b0.table:
        assert_array_equal(b0.table[name], b1.table[name])


def test_simulate_refuses_a_sensor_without_a_sampled_loop():
    plant = section22("textile")
    with pytest.raises(ParameterError, match=r"`sensor` needs a sampled controller \(period set\).*got a continuous"):
        mk.simulate(plant, mk.IntegralController(10.0), 0.05, t_end=1.0, sensor=Sensor(noise=1e-4))
    with pytest.raises(ParameterError, match=r"`sensor` needs a sampled controller.*method 'moreau'"):
        mk.simulate(plant, mk.IntegralController(10.0, period=0.01), 0.05, t_end=1.0, method="moreau",
                    sensor=Sensor(delay=0.01))
    with pytest.raises(ParameterError, match="`sensor` must be a mckibben.sim.Sensor or None; got dict"):
        mk.simulate(plant, _pi(), 0.05, t_end=1.0, sensor={"noise": 1e-3})
    with pytest.raises(ParameterError, match="`delay` must be a whole number of output steps"):
        mk.simulate(plant, _pi(), 0.05, t_end=1.0, sensor=Sensor(delay=0.0005))
    r = mk.simulate(plant, mk.IntegralController(10.0), 0.05, t_end=1.0, sensor=Sensor(seed=4))  # idle: allowed
    assert r.x[-1] > 0.0


# --- the batch: traces equal simulate's runs; force and sensor per run ------------------------------------------


def _cases():
    """(id, plant, controller, a state column, takes a force)."""
    joint = joint_plant("textile")
    return [
        ("twin", RAYON.plant(2.0), mk.PressureController.from_preset(RAYON), "p", True),
        ("muscle", section22("textile"), _pi(), "v", False),
        ("joint", joint, _joint_integral(joint), "p1", True),
    ]


def _reference_of(plant):
    return mk.StepSequence((0.0, 1.0), (0.1, 0.3)) if plant.POSITION_UNIT == "rad" else STEPS


@pytest.mark.parametrize("case", _cases(), ids=lambda c: c[0])
def test_batch_traces_equal_simulate_with_and_without_sensor_and_force(case):
    _, plant, ctl, col, force = case
    ref, t_end = _reference_of(plant), 2.5
    sensors = [None, Sensor(noise=1e-4, quantum=2e-5, delay=0.02, seed=3)] * 2
    runs = [dict(sensor=s, external_force=_hand if force and j >= 2 else None) for j, s in enumerate(sensors)]
    x0 = 0.1 if plant.POSITION_UNIT == "rad" else 0.0
    singles = [mk.simulate(plant, ctl, ref, t_end=t_end, x0=x0, **kw) for kw in runs]
    t = np.arange(int(round(t_end / DT)))* DT
    fe = np.stack([_hand(t) if kw["external_force"] else np.zeros(t.size) for kw in runs])
    kw = dict(reference=ref, t_end=t_end, x0=x0, sensor=sensors, external_force=fe if force else None)
    b = simulate_batch([plant] * 4, [ctl] * 4, traces=("x", "u", col), **kw)
    assert_array_equal(b.t, singles[0].t)
    for i, r in enumerate(singles):
        assert_array_equal(b.traces["x"][i], r.x)
        assert_array_equal(b.traces["u"][i], r.u)
        assert_array_equal(b.traces[col][i], r.states[col])
        assert b.table["final_x_m"][i] == r.x[-1]
    assert np.max(np.abs(singles[1].x - singles[0].x)) > 0.0
    if force:
        assert np.max(np.abs(singles[2].x - singles[0].x)) > 0.0
    plain = simulate_batch([plant] * 4, [ctl] * 4, **kw)
    assert plain.traces is None
    for name in b.table:
        assert_array_equal(b.table[name], plain.table[name])


def test_batch_force_from_a_callable_a_shared_row_and_per_run_rows_agree():
    plant, ctl = RAYON.plant(2.0), mk.PressureController.from_preset(RAYON)
    t = np.arange(2000) * DT
    kw = dict(reference=STEPS, t_end=2.0, traces=("x",))
    by_fn = simulate_batch([plant] * 2, [ctl] * 2, external_force=_hand, **kw).traces["x"]
    by_row = simulate_batch([plant] * 2, [ctl] * 2, external_force=_hand(t), **kw).traces["x"]
    per_run = simulate_batch([plant] * 2, [ctl] * 2, external_force=np.stack([_hand(t), 0 * t]), **kw).traces["x"]
    single = mk.simulate(plant, ctl, STEPS, t_end=2.0).x
    assert_array_equal(by_fn, by_row)
    assert_array_equal(per_run[0], by_fn[0])
    assert_array_equal(per_run[1], single)
    assert np.max(np.abs(by_fn[0] - single)) > 1e-4


def test_batch_continuous_runs_trace_position_and_command():
    plant, ctl = section22("viscous"), mk.IntegralController(15.0)
    r = mk.simulate(plant, ctl, STEPS, t_end=2.0)
    b = simulate_batch([plant, plant], [ctl, _pi()], reference=STEPS, t_end=2.0, traces=("u", "x"))
    assert_array_equal(b.traces["x"][0], r.x)
    assert_array_equal(b.traces["u"][0], r.u)
    assert_array_equal(b.traces["x"][1], mk.simulate(plant, _pi(), STEPS, t_end=2.0).x)


def test_batch_traces_are_nan_after_a_run_diverges(monkeypatch):
    plant = section22("viscous")
    bad = plant.pack()
    bad[plant.layouts()[0].index("gain")] = np.inf  # an infinite acceleration gain: non-finite once it moves
    pack = mk.MusclePlant.pack
    monkeypatch.setattr(mk.MusclePlant, "pack", lambda self: bad.copy() if self is plant else pack(self))
    ctl = _pi(lag=0.05)  # the command rises over steps: the run diverges some steps in
    with pytest.warns(mk.SimulationWarning, match="non-finite"):
        r = mk.simulate(plant, ctl, 0.05, t_end=1.0)
    b = simulate_batch([plant, section22("viscous")], [ctl] * 2, reference=0.05, t_end=1.0, traces=("x", "u", "v"))
    k = int(round(r.diverged_at / DT))
    assert 1 < k < r.t.size - 1 and b.table["diverged"].tolist() == [1.0, 0.0]
    for name, want in (("x", r.x), ("u", r.u), ("v", r.v)):
        got = b.traces[name][0]
        assert_array_equal(got, want)
        assert np.all(np.isnan(got[k:])) and np.all(np.isfinite(got[:k]))
        assert np.all(np.isfinite(b.traces[name][1]))


# --- the batch's refusals ----------------------------------------------------------------------------------------


def test_batch_refuses_what_a_run_cannot_take():
    muscle, twin = section22("textile"), RAYON.plant(2.0)
    tw = mk.PressureController.from_preset(RAYON)
    kw = dict(reference=STEPS, t_end=1.5)
    with pytest.raises(ParameterError, match=r"`external_force` must be zero for run 1: it has a MusclePlant"):
        simulate_batch([twin, muscle], [tw, _pi()], external_force=lambda t: 1.0 + 0.0 * t, **kw)
    with pytest.raises(ParameterError, match=r"`external_force` must be zero for run 0: it has a continuous 'integral'"):
        simulate_batch([muscle], [mk.IntegralController(10.0)], external_force=np.ones(1500), **kw)
    simulate_batch([twin, muscle], [tw, _pi()], external_force=np.stack([np.ones(1500), np.zeros(1500)]), **kw)
    with pytest.raises(ParameterError, match=r"`external_force` must have shape \(n,\) = \(1500,\) or \(N, n\) = \(2, 1500\).*got \(3, 1500\)"):
        simulate_batch([twin] * 2, [tw] * 2, external_force=np.zeros((3, 1500)), **kw)
    with pytest.raises(ParameterError, match="`external_force` must be finite"):
        simulate_batch([twin], [tw], external_force=np.full(1500, np.nan), **kw)
    with pytest.raises(ParameterError, match="`external_force` must be a callable t -> N or an array; got str"):
        simulate_batch([twin], [tw], external_force="hand", **kw)


def test_batch_refuses_a_sensor_it_cannot_use():
    muscle = section22("textile")
    kw = dict(reference=STEPS, t_end=1.5)
    with pytest.raises(ParameterError, match=r"`sensor\[1\]` needs a sampled controller \(period set\).*continuous"):
        simulate_batch([muscle] * 2, [_pi(), mk.IntegralController(10.0)], sensor=[None, Sensor(noise=1e-4)], **kw)
    with pytest.raises(ParameterError, match=r"`sensor` needs a sampled controller"):
        simulate_batch([muscle], [mk.IntegralController(10.0)], sensor=Sensor(delay=0.01), **kw)
    with pytest.raises(ParameterError, match=r"`sensor` must hold one Sensor per run \(2\); got 3"):
        simulate_batch([muscle] * 2, [_pi()] * 2, sensor=[None] * 3, **kw)
    with pytest.raises(ParameterError, match=r"`sensor\[0\]` must be a mckibben.sim.Sensor or None; got float"):
        simulate_batch([muscle], [_pi()], sensor=[0.1], **kw)
    with pytest.raises(ParameterError, match=r"`sensor` must be a Sensor, None or a sequence of 1; got float"):
        simulate_batch([muscle], [_pi()], sensor=0.1, **kw)


def test_batch_refuses_a_trace_it_cannot_give():
    muscle, joint = section22("textile"), joint_plant("textile")
    kw = dict(t_end=1.5)
    with pytest.raises(ParameterError, match=r"`traces` name 'p1' is not available in run 0 \(MusclePlant.*allowed: u, x, v, mode, s"):
        simulate_batch([muscle, joint], [_pi(), _joint_integral(joint)], x_d=0.05, traces=("x", "p1"), **kw)
    with pytest.raises(ParameterError, match=r"`traces` name 'v' is not available in run 1 .*continuous 'integral'.*allowed: x, u"):
        simulate_batch([muscle] * 2, [_pi(), mk.IntegralController(10.0)], x_d=0.05, traces=("v",), **kw)
    with pytest.raises(ParameterError, match="`traces` must be a sequence of names"):
        simulate_batch([muscle], [_pi()], x_d=0.05, traces="x", **kw)
    with pytest.raises(ParameterError, match="`traces` must not repeat a name"):
        simulate_batch([muscle], [_pi()], x_d=0.05, traces=("x", "x"), **kw)
    with pytest.raises(ParameterError, match=r"`traces` would take 4.47 GiB \(N = 600 runs x 1000001 samples x 1 names"):
        simulate_batch([muscle] * 600, [_pi()] * 600, x_d=0.05, t_end=1000.0, traces=("x",))
