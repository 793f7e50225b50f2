"""Tests of command validation and rate limiting (rotor_bearing_sim.node.commands)."""

import math

import numpy as np
import pytest
from rotor_bearing_sim.node.commands import command_refusal, CommandInput, RateLimiter


@pytest.mark.parametrize('value, reason', [
    (math.nan, 'speed_cmd = nan rev/min refused: must be finite'),
    (math.inf, 'speed_cmd = inf rev/min refused: must be finite'),
    (-math.inf, 'speed_cmd = -inf rev/min refused: must be finite'),
    (-1.0, 'speed_cmd = -1.0 rev/min refused: must be >= 0'),
    (12_000.5, 'speed_cmd = 12000.5 rev/min refused: must be <= max_speed_rpm = 12000.0'),
])
def test_bad_values_are_refused_with_value_and_limit(value, reason):
    """Each refusal is one line naming the value and the limit."""
    assert command_refusal('speed_cmd', value, 'rev/min', 'max_speed_rpm', 12_000.0) == reason


@pytest.mark.parametrize('value', [0.0, 1500.0, 12_000.0])
def test_values_within_limits_are_accepted(value):
    """0 and the limit itself are accepted."""
    assert command_refusal('speed_cmd', value, 'rev/min', 'max_speed_rpm', 12_000.0) is None


def test_command_input_keeps_the_last_good_target():
    """A refused command is counted and leaves the target as it was."""
    command = CommandInput('load_cmd', 'N', 'max_load_n', 100.0, RateLimiter(6.0, 10.0, 1e-5))
    assert command.offer(20.0) is None
    assert command.offer(math.nan) is not None
    assert command.offer(101.0) is not None
    assert (command.limiter.target, command.accepted, command.rejected) == (20.0, 1, 2)
    assert command.last_refusal == 'load_cmd = 101.0 N refused: must be <= max_load_n = 100.0'


def test_ramp_moves_at_the_rate_and_lands_on_the_target():
    """Per-step values rise by rate x dt each step, then stay exactly on the target."""
    limiter = RateLimiter(1000.0, 2000.0, 1e-5)          # 0.02 rev/min per step
    limiter.target = 1001.0
    values = limiter.ramp(30)                              # steps 1 .. 30
    assert np.allclose(np.diff(values), 0.02) and values[0] == pytest.approx(1000.02)
    rest = limiter.ramp(30)                                # steps 31 .. 60
    assert rest[-1] == 1001.0 and np.all(np.diff(rest) >= 0.0)
    assert np.count_nonzero(rest == 1001.0) == 11          # on target from step 50 on
    assert limiter.settled and limiter.ramp(5) == 1001.0   # settled: a scalar


def test_ramp_down_and_chunking_give_the_same_values():
    """A ramp split over chunks equals the ramp in one chunk (the speed is continuous)."""
    whole = RateLimiter(1500.0, 1000.0, 1e-5)
    whole.target = 1400.0
    chunked = RateLimiter(1500.0, 1000.0, 1e-5)
    chunked.target = 1400.0
    one = whole.ramp(12_000)
    chunks = (1, 999, 5000, 6000)
    parts = np.concatenate([np.broadcast_to(chunked.ramp(n), (n,)) for n in chunks])
    assert np.allclose(one, parts, rtol=0, atol=1e-9)
    assert one[-1] == parts[-1] == 1400.0 and np.all(np.diff(one) <= 0.0)


def test_rate_must_be_positive():
    """A zero or NaN rate limit is refused."""
    for rate in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match='max_rate_per_s'):
            RateLimiter(0.0, rate, 1e-5)


def test_limits_change_but_never_below_the_target():
    """New limits apply; a maximum below the current target is refused, naming both."""
    command = CommandInput('speed_cmd', 'rev/min', 'max_speed_rpm', 12_000.0,
                           RateLimiter(1500.0, 1000.0, 1e-5))
    assert command.limit_refusal(1500.0) is None
    assert command.limit_refusal(1000.0) == ('max_speed_rpm = 1000.0 is invalid: must be >= '
                                             'the current speed_cmd target 1500 rev/min')
    command.set_limits(2000.0, 50.0)
    assert command.offer(2500.0) is not None and command.limiter.max_rate_per_s == 50.0
