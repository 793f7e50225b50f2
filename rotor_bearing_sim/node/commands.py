"""Speed and load commands: validation against limits, and rate limiting per model step."""

import math
from typing import Optional, Union

import numpy as np


def command_refusal(topic: str, value: float, unit: str, max_name: str,
                    max_value: float) -> Optional[str]:
    """Return why a commanded value is refused (naming the value and the limit), or None."""
    if not math.isfinite(value):
        return f'{topic} = {value!r} {unit} refused: must be finite'
    if value < 0.0:
        return f'{topic} = {value!r} {unit} refused: must be >= 0'
    if value > max_value:
        return f'{topic} = {value!r} {unit} refused: must be <= {max_name} = {max_value!r}'
    return None


class RateLimiter:
    """The actual value of a commanded quantity, following its target at a bounded rate."""

    def __init__(self, value: float, max_rate_per_s: float, dt_s: float):
        """Start at `value` (also the target), moving at most `max_rate_per_s` (unit/s)."""
        if not max_rate_per_s > 0.0:
            raise ValueError(f'max_rate_per_s = {max_rate_per_s!r} is invalid: must be > 0')
        self.value = float(value)
        self.target = float(value)
        self.max_rate_per_s = float(max_rate_per_s)
        self.dt_s = float(dt_s)

    @property
    def settled(self) -> bool:
        """Return True when the actual value has reached the target."""
        return self.value == self.target

    def reset(self, value: float) -> None:
        """Jump to `value`, which also becomes the target."""
        self.value = float(value)
        self.target = float(value)

    def ramp(self, n_steps: int) -> Union[float, np.ndarray]:
        """
        Return the values for the next `n_steps` steps and move on by that many steps.

        A float while settled (the same value for every step); else an array of n_steps
        values: step i (0-based) takes min((i + 1) * rate * dt, remaining) towards the target.
        """
        if self.settled or n_steps <= 0:
            return self.value
        gap = self.target - self.value
        per_step = self.max_rate_per_s * self.dt_s
        moves = np.minimum(per_step * np.arange(1, n_steps + 1), abs(gap))
        values = self.value + math.copysign(1.0, gap) * moves
        if moves[-1] == abs(gap):
            values[moves == abs(gap)] = self.target      # land exactly on the target
        self.value = float(values[-1])
        return values


class CommandInput:
    """One command topic: checks each value against its limits and sets the target."""

    def __init__(self, topic: str, unit: str, max_name: str, max_value: float,
                 limiter: RateLimiter):
        """Accept values in [0, max_value] (unit `unit`) on `topic` for `limiter`."""
        self.topic = topic
        self.unit = unit
        self.max_name = max_name
        self.max_value = float(max_value)
        self.limiter = limiter
        self.accepted = 0
        self.rejected = 0
        self.last_refusal = ''

    def offer(self, value: float) -> Optional[str]:
        """Take `value` as the new target, or refuse it; return the refusal reason or None."""
        reason = command_refusal(self.topic, float(value), self.unit, self.max_name,
                                 self.max_value)
        if reason is None:
            self.limiter.target = float(value)
            self.accepted += 1
        else:
            self.rejected += 1
            self.last_refusal = reason
        return reason

    def set_limits(self, max_value: float, max_rate_per_s: float) -> None:
        """Take new limits: the highest value accepted and the rate of the actual value."""
        self.max_value = float(max_value)
        self.limiter.max_rate_per_s = float(max_rate_per_s)

    def limit_refusal(self, max_value: float) -> Optional[str]:
        """Return why `max_value` cannot be the new limit (below the target), or None."""
        if self.limiter.target > max_value:
            return (f'{self.max_name} = {max_value!r} is invalid: must be >= the current '
                    f'{self.topic} target {self.limiter.target:g} {self.unit}')
        return None
