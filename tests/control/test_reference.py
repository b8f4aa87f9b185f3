"""References: parsing, and the aliasing check of a sine against its sampling."""

import warnings

import numpy as np
import pytest

from mckibben.control.reference import (
    check_horizon,
    AliasingWarning,
    Sinusoid,
    Step,
    StepSequence,
    check_sampling,
    parse_reference,
)
from mckibben.errors import MckibbenError, ParameterError


def test_parse_reference_forms():
    assert parse_reference("step:0.05") == Step(0.05)
    assert parse_reference("step:0.02:0.09:8") == StepSequence((0.0, 8.0), (0.02, 0.09))
    s = parse_reference("sine:0.05:0.01:2")
    assert isinstance(s, Sinusoid) and s.value(0.125) == pytest.approx(0.06)


@pytest.mark.parametrize("text", ["", "step", "step:", "wobble:1", "steps:", "sine:0.05:0.01"])
def test_parse_reference_refuses_malformed_text(text):
    with pytest.raises(ParameterError, match="`reference`"):
        parse_reference(text)


@pytest.mark.parametrize(
    "freq, dt, period, warned",
    [
        (400.0, 1e-3, None, False),
        (500.0, 1e-3, None, True),  # exactly at Nyquist: every sample at the same phase
        (600.0, 1e-3, None, True),
        (40.0, 1e-3, 0.01, False),
        (60.0, 1e-3, 0.01, True),  # the sampled controller is the coarser sampling
    ],
)
def test_check_sampling_warns_at_and_above_nyquist(freq, dt, period, warned):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_sampling(Sinusoid(0.05, 0.01, freq), dt=dt, period=period)
    assert [issubclass(w.category, AliasingWarning) for w in caught] == ([True] if warned else [])
    if warned:
        assert f"{freq:g} Hz" in str(caught[0].message)


def test_aliasing_is_real_for_a_warned_frequency():
    # 600 Hz sampled at 1 kHz is indistinguishable from 400 Hz at the samples (phase-reversed).
    t = np.arange(100) * 1e-3
    fast, slow = Sinusoid(0.0, 1.0, 600.0), Sinusoid(0.0, 1.0, 400.0)
    np.testing.assert_allclose(fast.value(t), -slow.value(t), atol=1e-9)


def test_check_sampling_ignores_steps_and_validates_its_steps():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_sampling(Step(0.05), dt=1.0)
    with pytest.raises(ParameterError, match="`dt` must be a finite real number; got nan"):
        check_sampling(Step(0.05), dt=float("nan"))
    with pytest.raises(ParameterError, match="`period` must be > 0 s; got -1"):
        check_sampling(Sinusoid(0.05, 0.01, 1.0), dt=1e-3, period=-1.0)
    assert issubclass(AliasingWarning, MckibbenError) and issubclass(AliasingWarning, UserWarning)


def test_check_horizon_refuses_a_change_at_or_after_t_end():
    with pytest.raises(ParameterError, match=r"`reference` changes at t = 20 s, at or after t_end = 10 s"):
        check_horizon(parse_reference("step:0.02:0.05:20"), t_end=10.0)
    with pytest.raises(ParameterError, match=r"changes at t = 10 s, at or after t_end = 10 s"):
        check_horizon(parse_reference("steps:0=0.02,10=0.05"), t_end=10.0)
    with pytest.raises(ParameterError, match=r"`t_end` must be a finite real number; got inf"):
        check_horizon(parse_reference("step:0.05"), t_end=float("inf"))
    for ok in ("steps:0=0.02,9.9=0.05", "step:0.05", "sine:0.05:0.01:0.5"):
        check_horizon(parse_reference(ok), t_end=10.0)

