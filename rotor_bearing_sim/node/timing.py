"""
Wall-clock stepping: how many model steps are due, and how late the ticks run.

All wall times are integer nanoseconds of a monotonic clock (`time.monotonic_ns()`, the
same clock as ROS steady time).
"""

from typing import Optional

NS_PER_S = 1_000_000_000


class StepClock:
    """Steps due at a wall time: elapsed wall time x real_time_factor x steps per second."""

    def __init__(self, steps_per_second: int, real_time_factor: float, now_ns: int):
        """Start counting at `now_ns` with sim step 0; real_time_factor 0 is flat out."""
        self.steps_per_second = int(steps_per_second)
        self._anchor_ns = int(now_ns)
        self._anchor_steps = 0
        self.real_time_factor = float(real_time_factor)

    @property
    def flat_out(self) -> bool:
        """Return True when the model runs as fast as it can (real_time_factor 0)."""
        return self.real_time_factor == 0.0

    def target_steps(self, now_ns: int) -> Optional[int]:
        """Return the total steps that should be done by `now_ns` (None when flat out)."""
        if self.flat_out:
            return None
        elapsed = int(now_ns) - self._anchor_ns
        if self.real_time_factor == 1.0:
            return self._anchor_steps + elapsed * self.steps_per_second // NS_PER_S
        return self._anchor_steps + int(elapsed * self.real_time_factor
                                        * self.steps_per_second / NS_PER_S)

    def steps_due(self, now_ns: int, steps_done: int) -> Optional[int]:
        """Return the steps still to do at `now_ns` (never negative; None when flat out)."""
        target = self.target_steps(now_ns)
        return None if target is None else max(0, target - steps_done)

    def wall_ns_of_step(self, step: int) -> Optional[int]:
        """Return the wall time at which sim step `step` falls due (None when flat out)."""
        if self.flat_out:
            return None
        return self._anchor_ns + int((step - self._anchor_steps) * NS_PER_S
                                     / (self.real_time_factor * self.steps_per_second))

    def set_real_time_factor(self, real_time_factor: float, now_ns: int,
                             steps_done: int) -> None:
        """Change the rate from `now_ns` on, keeping the backlog of steps due at that time."""
        due = self.steps_due(now_ns, steps_done)
        self._anchor_ns = int(now_ns)
        self._anchor_steps = steps_done + (due or 0)
        self.real_time_factor = float(real_time_factor)

    def restart(self, now_ns: int, steps_done: int) -> None:
        """Count from `now_ns` with `steps_done` done and nothing due (after a pause)."""
        self._anchor_ns = int(now_ns)
        self._anchor_steps = int(steps_done)


class TickMonitor:
    """Lateness of timer ticks against their schedule start + k * period."""

    def __init__(self, period_ns: int, start_ns: int, late_after_ns: int):
        """Expect ticks at start_ns + k * period_ns; later than `late_after_ns` is late."""
        self.period_ns = int(period_ns)
        self.late_after_ns = int(late_after_ns)
        self._next_ns = int(start_ns) + self.period_ns
        self.ticks = 0
        self.late_ticks = 0
        self.missed_slots = 0
        self.worst_lateness_ns = 0
        self._period_worst_ns = 0

    def tick(self, now_ns: int) -> int:
        """Record a tick at `now_ns`; return its lateness (ns, 0 if early or on time)."""
        lateness = max(0, int(now_ns) - self._next_ns)
        self.ticks += 1
        self.worst_lateness_ns = max(self.worst_lateness_ns, lateness)
        self._period_worst_ns = max(self._period_worst_ns, lateness)
        if lateness > self.late_after_ns:
            self.late_ticks += 1
        # Slots that passed without a tick are not owed: the next is the first one ahead.
        slots = lateness // self.period_ns
        self.missed_slots += slots
        self._next_ns += (slots + 1) * self.period_ns
        return lateness

    def end_period(self) -> int:
        """Return the worst lateness (ns) since the previous call, and start a new period."""
        worst, self._period_worst_ns = self._period_worst_ns, 0
        return worst
