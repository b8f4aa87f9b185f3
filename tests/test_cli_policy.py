"""`--controller policy --policy FILE`: simulate and run (the simulated rig), with the rig loop's stops unchanged."""

import json

import numpy as np
import pytest

import mckibben as mk
from mckibben.cli import main
from mckibben.control.policy import PolicyController
from mckibben.models.presets import load_preset
from mckibben.rig import SafetyLimits, SimulatedRig, run
from tests.control.policy_files import linear_policy
from tests.rig.test_loop import _Faulty as Faulty  # the rig loop's own faulty rig


@pytest.fixture
def files(tmp_path):
    """A proportional policy (pressure mode), an integral one (increment mode, the rayon's tuned 41.9 bar/(m s))
    and one for a 6 bar converter, all at the environment's 10 ms."""
    return {
        "p": str(linear_policy(tmp_path / "p.npz", k=50.0, period=0.01)),
        "i": str(linear_policy(tmp_path / "i.npz", k=41.9, action="increment", period=0.01)),
        "p6": str(linear_policy(tmp_path / "p6.npz", k=50.0, period=0.01, p_max_bar=6.0)),
    }


def _json(argv, capsys):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_prints_the_metrics_of_the_library_run(files, capsys):
    out = _json(["simulate", "--controller", "policy", "--policy", files["p"], "--t-end", "3", "--json"], capsys)
    res = mk.simulate(mk.MusclePlant.from_ratios(), PolicyController(files["p"]), mk.Step(0.07), t_end=3.0)
    assert out["final_x_m"] == res.x[-1] and out["max_x_m"] == res.x.max()
    assert out["controller"] == {"name": "policy", "parameters": {"policy": files["p"], "period": 0.01}}
    # A proportional law keeps an offset: the muscle needs a pressure to hold its load.
    assert 0.0 < 0.07 - out["final_x_m"] < 0.07


def test_simulate_on_the_twin_at_the_files_period_or_at_period(files, capsys):
    argv = ["simulate", "--plant", "twin", "--controller", "policy", "--policy", files["i"], "--t-end", "4", "--json"]
    out = _json(argv, capsys)
    assert out["plant"] == "twin" and out["controller"]["parameters"]["period"] == 0.01
    assert abs(out["final_x_m"] - 0.07) < 1e-3  # the integral policy reaches the default x_d = 7 cm
    assert 0.0 < out["final_pressure_bar"] < 5.0
    out = _json(argv + ["--period", "0.005"], capsys)
    assert out["controller"]["parameters"]["period"] == 0.005


def _exit_2(argv, msg, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert msg in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("argv, msg", [
    (["simulate", "--controller", "policy"], "`--policy` is required with --controller policy"),
    (["simulate", "--controller", "pid", "--policy", "{p}"], "`--policy` does not apply to --controller pid"),
    (["simulate", "--controller", "policy", "--policy", "{p}", "--ki", "3"],
     "`--ki` does not apply to --controller policy (its flags: --policy, --period)"),
    (["simulate", "--plant", "twin", "--controller", "policy", "--policy", "{p6}"],
     "its p_max_bar = 6 bar must be the twin's converter full scale, 5 bar"),
    (["simulate", "--controller", "policy", "--policy", "{missing}"], "missing.npz: cannot be read"),
    (["stability", "--controller", "policy", "--policy", "{p}"], "has no closed-form equilibrium state"),
])
def test_simulate_refusals(argv, msg, files, tmp_path, capsys):
    names = {**files, "missing": str(tmp_path / "missing.npz")}
    _exit_2([a.format(**names) for a in argv], msg, capsys)


# -- run, on the in-process simulated rig (real time: short runs) --------------------------------------------
def test_run_tracks_a_step_on_the_simulated_rig(files, capsys):
    argv = ["run", "--rig", "sim:rayon", "--controller", "policy", "--policy", files["i"],
            "--reference", "step:0.02:0.05:0.5", "--duration", "3", "--quiet", "--json"]
    out = _json(argv, capsys)
    assert out["stop_reason"] == "duration" and out["vented"]
    assert out["final_x_m"] == pytest.approx(0.05, abs=2.5e-3)  # inside the 5 % band of the 3 cm step


@pytest.mark.parametrize("extra, msg", [
    (["--policy", "{p}", "--period", "0.005"], "`--period` must be the policy's training period 0.01 s"),
    (["--policy", "{p6}"], "its p_max_bar = 6 bar must be the rig's full scale, 5 bar"),
    (["--policy", "{p}", "--gains", "k_p=1"], "`--gains` does not apply to --controller policy"),
    (["--policy", "{p}", "--ki", "3"], "`--ki` does not apply to --controller policy"),
    ([], "`--policy` is required with --controller policy"),
    (["--policy", "{p}", "--rig", "sim:laas-elbow", "--plant", "joint"], "`--controller policy` runs one muscle"),
    # Outside the stroke: the loop's own check refuses it before the rig opens, as for any controller.
    (["--policy", "{p}", "--reference", "step:0.02:0.5:0.5"], "`levels[1]` must lie in [0, 0.1342"),
])
def test_run_refusals(extra, msg, files, capsys):
    argv = ["run", "--rig", "sim:rayon", "--controller", "policy", "--duration", "1", "--quiet"]
    extra = [a.format(**files) for a in extra]
    if "--rig" in extra:
        argv = argv[:1] + argv[3:]
    _exit_2(argv + extra, msg, capsys)


def test_run_refuses_a_policy_file_for_another_controller(files, capsys):
    _exit_2(["run", "--rig", "sim:rayon", "--policy", files["p"], "--duration", "1", "--quiet"],
            "`--policy` applies to --controller policy; got --controller integral", capsys)


@pytest.mark.parametrize("kind, reason", [("nan", "nonfinite_reading"), ("jump", "position_jump")])
def test_a_bad_reading_stops_a_policy_and_vents(kind, reason, files):
    rig = Faulty(SimulatedRig(load_preset("rayon").plant(1.0)), kind, after=30)
    res = run(rig, PolicyController(files["i"]), mk.Step(0.05), period=0.01, duration=5.0)
    assert res.stop_reason == reason and res.faulted and res.vented
    assert rig.writes[-1] == 0.0 and max(rig.writes) > 0.0  # it had commanded a pressure, then vented
    assert res.t.size < 40  # stopped at the fault, not at the duration


def test_the_loop_rate_limits_and_clamps_a_policys_jump(tmp_path):
    rig = Faulty(SimulatedRig(load_preset("rayon").plant(1.0)), "none", after=10**9)
    strong = PolicyController(linear_policy(tmp_path / "strong.npz", k=500.0, period=0.01))  # 5 bar at once
    res = run(rig, strong, mk.Step(0.1), period=0.01, duration=1.0,
              limits=SafetyLimits(max_rate_bar_per_s=5.0))
    assert res.stop_reason == "duration"
    assert np.all(np.diff(res.p_cmd) <= 5.0 * res.cycle[1:] + 1e-9)
    assert np.max(np.diff(res.p_cmd)) > 0.9 * 5.0 * 0.01 and max(rig.writes) <= rig.p_max_bar


def test_a_lower_ceiling_clips_a_policy_rather_than_rescaling_it(tmp_path):
    """A policy's command means bar: under a 2 bar ceiling it is clipped at 2 bar, and below the ceiling it is
    the pressure the policy asked for (a rescale onto the ceiling would give 2/5 of it)."""
    ctl = PolicyController(str(linear_policy(tmp_path / "p.npz", k=200.0, period=0.01)))
    res = run(SimulatedRig(load_preset("rayon").plant(1.0)), ctl, mk.Step(0.06), period=0.01, duration=1.5,
              limits=SafetyLimits(p_max_bar=2.0, max_rate_bar_per_s=1000.0), install_signal_handlers=False)
    asked = np.clip(200.0 * (np.asarray(res.x_ref) - np.asarray(res.x)), 0.0, 5.0)
    p = np.asarray(res.p_cmd)
    below = asked < 1.9
    assert below.any() and (~below).any()
    np.testing.assert_allclose(p[below], asked[below], atol=1e-6)
    np.testing.assert_allclose(p[~below], np.minimum(asked[~below], 2.0), atol=1e-6)


def test_a_policy_whose_network_overflows_stops_the_rig_and_vents(tmp_path):
    """A non-finite action is a fault: the loop stops on it (controller_nonfinite) and vents, as the env does."""
    from mckibben.control.policy import save_policy

    path = save_policy(tmp_path / "nan.npz", [np.full((2, 4), 1e300), np.array([[1e300, 1e300], [-1e300, -1e300]]),
                                              np.ones((1, 2))],
                       [np.full(2, 1e300), np.zeros(2), np.zeros(1)], activation="identity", obs_mean=np.zeros(4),
                       obs_scale=np.ones(4), action="pressure", p_max_bar=5.0, period=0.01)
    rig = Faulty(SimulatedRig(load_preset("rayon").plant(1.0)), "none", after=10**9)
    with np.errstate(over="ignore", invalid="ignore"):
        res = run(rig, PolicyController(str(path)), mk.Step(0.05), period=0.01, duration=2.0,
                  install_signal_handlers=False)
    assert res.stop_reason == "controller_nonfinite" and res.faulted and res.vented
    assert rig.writes[-1] == 0.0


def test_run_refuses_a_rate_limit_below_the_policys(tmp_path, capsys):
    from mckibben.control.policy import save_policy

    path = save_policy(tmp_path / "r.npz", [np.array([[-50.0, 0.0, 50.0, 0.0]])], [np.zeros(1)],
                       activation="identity", obs_mean=np.zeros(4), obs_scale=np.ones(4), action="pressure",
                       p_max_bar=5.0, period=0.01, max_rate_bar_per_s=20.0)
    assert main(["run", "--rig", "sim:rayon", "--controller", "policy", "--policy", str(path), "--max-rate", "5",
                 "--duration", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "`--max-rate` must be at least the policy's rate limit 20 bar/s" in err and "got 5" in err
