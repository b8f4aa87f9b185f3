"""Friction and static identification on data synthesised by the twin."""

import warnings

import numpy as np
import pytest

import mckibben as mk
from mckibben.analysis import identification as idf
from mckibben.experiments import identification as ei


def test_friction_recovered_within_5_percent():
    rec = ei.synth_friction_record()
    fit = idf.fit_friction(rec.t, rec.x, rec.force_N)
    truth = rec.truth
    for got, true in ((fit.fs_N, truth.f_s), (fit.fk_N, truth.f_k), (fit.vk_mps, truth.v_k)):
        assert abs(got / true - 1) < 0.05
    lo, hi = fit.intervals["fk_N"]
    assert lo < truth.f_k < hi
    assert len(fit.segments) == 10
    assert fit.fk_N / fit.fs_N == pytest.approx(3.7, rel=0.05)


def test_friction_with_heavier_noise_and_inertia_correction():
    rec = ei.synth_friction_record(force_noise_N=10.0, seed=11)
    fit = idf.fit_friction(rec.t, rec.x, rec.force_N, mass_kg=rec.mass_kg)
    assert abs(fit.fs_N / rec.truth.f_s - 1) < 0.05
    assert abs(fit.vk_mps / rec.truth.v_k - 1) < 0.05


def test_friction_needs_constant_speed_segments():
    t = np.linspace(0, 2, 2001)
    x = 0.05 * np.sin(2 * np.pi * t)  # never at constant speed
    with pytest.raises(idf.DataError, match="need at least 4 near-constant-velocity segments"):
        idf.fit_friction(t, x, np.ones_like(t))


def test_static_recovered_within_5_percent():
    sd = ei.synth_static_data(force_noise_N=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", idf.IdentificationWarning)
        fit = idf.fit_static(sd.pressure_bar, sd.contraction, sd.force_N, length_m=0.36)
    m = sd.truth
    assert abs(fit.r0_m / m.radius - 1) < 0.05
    assert abs(fit.alpha0_deg / m.braid_angle_deg - 1) < 0.05
    assert abs(fit.k / m.k - 1) < 0.05


def test_static_tradeoff_is_reported_and_fixing_r0_resolves_it():
    sd = ei.synth_static_data(force_noise_N=5.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", idf.IdentificationWarning)
        fit = idf.fit_static(sd.pressure_bar, sd.contraction, sd.force_N, length_m=0.36)
    msgs = [str(w.message) for w in caught]
    assert any("strongly correlated" in m for m in msgs) and any("poorly determined" in m for m in msgs)
    assert fit.warnings and set(fit.warnings) == set(msgs)
    assert fit.correlation[("r0_m", "alpha0_deg")] > 0.95
    lo, hi = fit.intervals["r0_m"]
    assert hi - lo > 0.1 * fit.r0_m  # wide, and said so
    with warnings.catch_warnings():
        warnings.simplefilter("error", idf.IdentificationWarning)
        fixed = idf.fit_static(sd.pressure_bar, sd.contraction, sd.force_N, length_m=0.36, fix=["r0_m=0.008"])
    assert fixed.r0_m == 0.008 and "r0_m" not in fixed.intervals
    assert abs(fixed.alpha0_deg / 23.0 - 1) < 0.05 and abs(fixed.k / 1.15 - 1) < 0.05


def test_static_fix_errors():
    sd = ei.synth_static_data()
    args = (sd.pressure_bar, sd.contraction, sd.force_N)
    with pytest.raises(mk.ParameterError, match="`fix` parameter must be one of r0_m, alpha0_deg, k; got 'radius'"):
        idf.fit_static(*args, length_m=0.36, fix=["radius=0.008"])
    with pytest.raises(mk.ParameterError, match="look like name=value"):
        idf.fit_static(*args, length_m=0.36, fix=["r0_m"])
    with pytest.raises(mk.ParameterError, match="leaves nothing to fit"):
        idf.fit_static(*args, length_m=0.36, fix={"r0_m": 0.008, "alpha0_deg": 23.0, "k": 1.0})


def _write(tmp_path, text):
    f = tmp_path / "d.csv"
    f.write_text(text)
    return f


def test_csv_errors_name_the_problem(tmp_path):
    good = "t,x,force_N\n" + "".join(f"{i * 0.01},{i * 1e-3},{5.0}\n" for i in range(30))
    cols = idf.read_columns(_write(tmp_path, good), ("t", "x", "force_N"), time_column="t")
    assert cols["t"].size == 30
    with pytest.raises(idf.DataError, match=r"d.csv: missing column\(s\) 'force_N'; found 't', 'x', 'f'"):
        idf.read_columns(_write(tmp_path, good.replace("force_N", "f")), ("t", "x", "force_N"))
    bad = good.replace("0.02,0.002,5.0", "0.02,abc,5.0")
    with pytest.raises(idf.DataError, match=r"d.csv: row 4, column 'x': not a number: 'abc'"):
        idf.read_columns(_write(tmp_path, bad), ("t", "x", "force_N"))
    short = "t,x,force_N\n" + "".join(f"{i},{i},{i}\n" for i in range(5))
    with pytest.raises(idf.DataError, match="too few points: 5 rows, at least 20 needed"):
        idf.read_columns(_write(tmp_path, short), ("t", "x", "force_N"))
    back = good.replace("0.05,0.005", "0.01,0.005")
    with pytest.raises(idf.DataError, match=r"column 't' must increase strictly; row 7"):
        idf.read_columns(_write(tmp_path, back), ("t", "x", "force_N"), time_column="t")
    with pytest.raises(idf.DataError, match="not finite"):
        idf.read_columns(_write(tmp_path, good.replace("0.03,0.003", "nan,0.003")), ("t", "x", "force_N"))
    with pytest.raises(idf.DataError, match="cannot be read"):
        idf.read_columns(tmp_path / "none.csv", ("t",))
    assert issubclass(idf.DataError, ValueError)


def test_synthetic_data_are_reproducible():
    a, b = ei.synth_friction_record(), ei.synth_friction_record()
    np.testing.assert_array_equal(a.force_N, b.force_N)
    assert ei.fig4().fit.fs_N == ei.fig4().fit.fs_N
