"""The linear black-box baseline: simulation against scipy's, recovery of a known model, its table, refusals,
and one excerpt of a real LAAS elbow log."""

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from mckibben.analysis.baseline import BaselineData, LinearBaseline, fit_baseline, rms_errors
from mckibben.errors import DataError, ParameterError
from mckibben.experiments.joint_data import data_dir, read_log
from mckibben.models.mckibben import BAR

EXCERPT = Path(__file__).resolve().parents[1] / "data" / "laas_elbow_excerpt.csv"
H = 0.01  # s, the logs' step
POLES = np.array([-4.0, -1.5 + 6.0j, -1.5 - 6.0j])  # 1/s: a real pole and a pair ringing near 1 Hz
GAINS = np.array([5e-6, -3e-6])  # rad/Pa, the static gains of the two pressures
ZEROS = np.array([-8.0, -20.0])  # 1/s, one zero per input
DELAY = 6  # samples


def _truth(delay_s=DELAY * H) -> LinearBaseline:
    _, a1, a2, a3 = np.real(np.poly(POLES))
    # B_j(s) = g_j a3 (1 - s / z_j): static gain g_j, one zero at z_j
    num = [(0.0, -g * a3 / z, g * a3) for g, z in zip(GAINS, ZEROS)]
    return LinearBaseline(den=(a1, a2, a3), num=tuple(num), delay_s=delay_s, input_offsets=(2e5, 2e5),
                          output_offset=0.1, input_names=("p1_Pa", "p2_Pa"), output_name="theta_rad")


def _steps(rng, n, mean_pa, size_pa, hold):
    """Pressure steps (Pa) held for ``hold`` samples each, random levels."""
    levels = mean_pa + size_pa * rng.uniform(-1.0, 1.0, n // hold + 1)
    return np.repeat(levels, hold)[:n]


def _lsim(model: LinearBaseline, t, u, y0):
    """scipy's zero-order-hold simulation of each B_j / A, the inputs shifted by the delay (whole samples)."""
    d = int(round(model.delay_s / (t[1] - t[0])))
    du = u - u[0]
    du = np.vstack([np.zeros((d, u.shape[1])), du[: u.shape[0] - d]])
    y = np.full(t.size, float(y0))
    for j, num in enumerate(model.num):
        y += signal.lsim((np.trim_zeros(num, "f"), (1.0, *model.den)), du[:, j], t, interp=False)[1]
    return y


def test_simulate_matches_scipy_and_settles_at_the_static_gain():
    m = _truth()
    t = np.arange(1500) * H
    u = np.column_stack([np.r_[np.full(100, 2e5), np.full(1400, 3e5)], np.full(1500, 2.5e5)])
    y = m.simulate(t, u, y0=0.2)
    assert np.allclose(y, _lsim(m, t, u, 0.2), rtol=0, atol=1e-9)
    assert np.allclose(y[: 100 + DELAY + 1], 0.2, rtol=0, atol=1e-12)  # at rest until the delayed step arrives
    assert y[-1] == pytest.approx(0.2 + GAINS[0] * 1e5, rel=1e-4)  # 14 s = 56 time constants of the slow pole
    # without y0: the model's own equilibrium at the first inputs, on its static line
    free = m.simulate(t, u)
    assert free[0] == pytest.approx(0.1 + GAINS @ (u[0] - 2e5))
    assert np.allclose(free - free[0], y - y[0])


def test_uneven_steps_and_a_delay_between_samples_are_integrated_exactly():
    m = _truth(delay_s=0.055)  # 5.5 samples of 0.01 s: the delayed inputs change between samples
    rng = np.random.default_rng(3)
    fine_t = np.arange(2000) * (H / 2)  # 11 whole samples of 0.005 s: the uniform, filtered path
    u = np.column_stack([_steps(rng, 2000, 2e5, 1e5, 120), _steps(rng, 2000, 2e5, 1e5, 90)])
    ref = m.simulate(fine_t, u, y0=0.0)
    assert np.allclose(ref, _lsim(m, fine_t, u, 0.0), atol=1e-9)
    # every other sample: steps of 0.01 s, delay 5.5 samples -> the piecewise path; then drop samples
    # where the input holds (so the held input is the same) to make the steps uneven
    keep = np.zeros(2000, bool)
    keep[::2] = True
    held = np.r_[False, np.all(u[1:] == u[:-1], axis=1)]
    keep &= ~(held & (rng.uniform(size=2000) < 0.4) & (np.arange(2000) % 2 == 0))
    keep[0] = True
    assert np.ptp(np.diff(fine_t[keep])) > H  # uneven indeed
    assert np.allclose(m.simulate(fine_t[keep], u[keep], y0=0.0), ref[keep], atol=1e-9)


def _noisy_logs(m, seconds=30.0, seed=1, noise=1e-3):
    rng = np.random.default_rng(seed)
    n = int(seconds / H)
    logs = []
    for k in range(2):
        t = np.arange(n) * H
        u = np.column_stack([_steps(rng, n, 2e5, 1e5, 230 + 40 * k), _steps(rng, n, 2e5, 1e5, 310 - 50 * k)])
        y = _lsim(m, t, u, 0.3) + rng.normal(0.0, noise, n)
        logs.append(BaselineData(t, u, y, f"log{k}"))
    return logs


def test_a_known_model_is_recovered_from_noisy_logs():
    """Two 30 s logs of independent pressure steps (about 0.5 rad of swing), 1e-3 rad white noise.

    Tolerances. The truth is in the model set, so the output-error optimum fits the fit logs at least as well
    as the truth does. The estimate's errors come mostly from each log's start at its first *measured*
    output: a constant error of about one noise sd (1e-3 rad, 0.2 % of the swing) over the whole log, which
    the slow real pole and the gains partly absorb: 3 % on the poles and 2 % on the static gains (a few
    times the 0.2 %), and the noise-free responses on new inputs within 3 noise sd rms. The dead time
    trades against the numerators' zeros (e^{-s delta} ~ 1 - s delta is taken up by the free s^2
    coefficient where, as here, the true numerator is of first order), so it is pinned only to a few
    samples: within 3 (0.03 s) of the truth.
    """
    m = _truth()
    logs = _noisy_logs(m)
    fit = fit_baseline(logs, input_names=m.input_names, output_name="theta_rad")
    rms = rms_errors(fit, logs)
    assert set(rms) == {"log0", "log1", "pooled"}
    assert rms["pooled"] <= rms_errors(m, logs)["pooled"] * (1.0 + 1e-6)
    assert abs(fit.delay_s - m.delay_s) <= 3.5 * H
    got, want = np.sort_complex(fit.poles()), np.sort_complex(m.poles())
    assert np.all(np.abs(got - want) <= 0.03 * np.abs(want))
    assert np.allclose(fit.dc_gains, GAINS, rtol=0.02)
    new = _noisy_logs(m, seconds=10.0, seed=9, noise=0.0)
    gap = np.concatenate([fit.simulate(g.t, g.inputs, 0.0) - m.simulate(g.t, g.inputs, 0.0) for g in new])
    assert np.sqrt(np.mean(gap ** 2)) < 3e-3
    assert fit.input_offsets == pytest.approx(np.mean(np.vstack([g.inputs for g in logs]), axis=0))


def _toml(d: dict) -> str:
    """A TOML table of plain floats, lists and strings (what to_dict promises)."""
    return "\n".join(f"{k} = {json.dumps(v)}" for k, v in d.items())


def test_the_table_round_trips_through_toml():
    m = _truth()
    d = m.to_dict()
    assert LinearBaseline.from_dict(d) == m
    back = LinearBaseline.from_dict(tomllib.loads(_toml(d)))
    assert back == m and isinstance(back.num[0], tuple)
    t = np.arange(300) * H
    u = np.column_stack([np.linspace(2e5, 3e5, 300), np.full(300, 2e5)])
    assert np.array_equal(back.simulate(t, u), m.simulate(t, u))


def test_refusals_name_the_argument():
    m = _truth()
    t = np.arange(50) * H
    u = np.full((50, 2), 2e5)
    bad = u.copy()
    bad[7, 1] = np.nan
    for args, err, what in (((t, bad), DataError, "`inputs` must be finite"),
                            ((t, u[:, :1]), DataError, r"`inputs` must have shape \(50, 2\)"),
                            ((t[::-1], u), DataError, "`t` must increase"),
                            ((t, u, np.nan), ParameterError, "`y0`")):
        with pytest.raises(err, match=what):
            m.simulate(*args)
    d = m.to_dict()
    for key, value, what in (("den", [1.0, 1.0, 2.0], "stable"), ("den", [-1.0, 1.0, 1.0], "stable"),
                             ("num", [[0.0, 1.0, 1.0], [1.0, 1.0]], r"`num\[1\]`"),
                             ("delay_s", -0.1, "`delay_s` must be >= 0"),
                             ("output_offset", float("nan"), "`output_offset`"),
                             ("input_names", ["p1_Pa", "p1_Pa"], "`input_names`")):
        with pytest.raises(ParameterError, match=what):
            LinearBaseline.from_dict(dict(d, **{key: value}))
    with pytest.raises(ParameterError, match="missing: delay_s; unknown: gain"):
        LinearBaseline.from_dict({**{k: v for k, v in d.items() if k != "delay_s"}, "gain": 1.0})
    log = BaselineData(t, np.column_stack([np.linspace(1e5, 2e5, 50), u[:, 1]]), np.zeros(50), "a")
    kw = dict(input_names=("p1_Pa", "p2_Pa"), output_name="theta_rad")
    with pytest.raises(DataError, match=r"`logs\[1\].output` must be finite"):
        fit_baseline([log, log._replace(output=np.r_[np.nan, np.zeros(49)])], **kw)
    with pytest.raises(DataError, match=r"`logs\[0\].t` must increase"):
        fit_baseline([log._replace(t=t[::-1])], **kw)
    with pytest.raises(DataError, match="never change their inputs"):
        fit_baseline([log._replace(inputs=u)], **kw)
    with pytest.raises(ParameterError, match=r"`delays_s\[1\]` must be >= 0"):
        fit_baseline([log], delays_s=[0.0, -0.01], **kw)
    with pytest.raises(ParameterError, match=r"`delays_s` must be shorter than the shortest log"):
        fit_baseline([log], delays_s=[0.0, 1e3], **kw)
    with pytest.raises(ParameterError, match="`input_names`"):
        fit_baseline([log], input_names=(), output_name="theta_rad")


def _real_excerpt() -> BaselineData:
    """The first 60 s of simwithinitpres6step1 (100 Hz) from the shared logs; where they are absent, the
    committed excerpt of simwithinitpres4step1 (every 50th row, 0.5 s apart) that
    tests/experiments/test_joint_data.py reads."""
    try:
        log = read_log(data_dir() / "simwithinitpres6step1.csv")
    except DataError:
        log = read_log(EXCERPT)
    sel = log["t_s"] <= 60.0
    p = np.column_stack([log["p1_bar"][sel], log["p2_bar"][sel]]) * BAR
    return BaselineData(log["t_s"][sel], p, log["theta_rad"][sel], "excerpt")


def test_on_a_real_log_the_fit_beats_a_constant():
    log = _real_excerpt()
    assert np.max(np.ptp(log.inputs, axis=0)) > 1e5  # the excerpt steps its pressures by at least 1 bar
    fit = fit_baseline([log], input_names=("p1_Pa", "p2_Pa"), output_name="theta_rad")
    constant = float(np.sqrt(np.mean((log.output - np.mean(log.output)) ** 2)))
    assert rms_errors(fit, [log])["pooled"] < 0.5 * constant
    assert np.all(fit.poles().real < 0.0) and 0.0 <= fit.delay_s <= 0.3
