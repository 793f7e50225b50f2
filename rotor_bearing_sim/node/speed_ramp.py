"""
speed_ramp: publish a speed profile to `speed_cmd` (the topic-based speed ramp).

Profiles are piecewise linear in (time, rpm) points, time in seconds from the start:

    speed_ramp linear --start 1000 --end 3000 --duration 20
    speed_ramp steps --speeds 1000 1500 2000 --hold 5
    speed_ramp points 0:1000 5:1000 15:3000
    speed_ramp file profile.yaml        # a list of [t, rpm] pairs, or {points: [...]}

Time is the node clock: wall time, or sim time with `--ros-args -p use_sim_time:=true`.
The profile starts once `speed_cmd` has a subscriber (or after `--wait` s) and is
sampled at `--rate` Hz until its last point. It exits once the subscribers have
acknowledged the last command (at most 5 s later), so a lost packet is resent.
"""

import argparse
import bisect
from pathlib import Path
import sys
import time
from typing import List, Optional, Sequence, Tuple

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rotor_bearing_sim.node.shutdown import init_interruptible
from std_msgs.msg import Float64
import yaml

NS_PER_S = 1_000_000_000
ACK_TIMEOUT_S = 5.0             # longer than the DDS heartbeat period


class SpeedProfile:
    """A piecewise-linear speed profile through (time s, speed rev/min) points."""

    def __init__(self, points: Sequence[Tuple[float, float]]):
        """Check the points: at least one, times from 0 and non-decreasing, speeds >= 0."""
        pts = [(float(t), float(v)) for t, v in points]
        if not pts:
            raise ValueError('profile is empty: give at least one (time, rpm) point')
        for i, (t, v) in enumerate(pts):
            if not (t >= 0.0 and t < float('inf')):
                raise ValueError(f'point {i}: time = {t!r} s is invalid: must be finite, >= 0')
            if not (v >= 0.0 and v < float('inf')):
                raise ValueError(f'point {i}: speed = {v!r} rev/min is invalid: must be '
                                 'finite, >= 0')
            if i and t < pts[i - 1][0]:
                raise ValueError(f'point {i}: time = {t!r} s is invalid: must be >= the '
                                 f'previous time {pts[i - 1][0]!r} s')
        self.points = pts
        self._times = [t for t, _ in pts]

    @property
    def duration_s(self) -> float:
        """Time of the last point, s."""
        return self._times[-1]

    def speed_at(self, t_s: float) -> float:
        """Return the speed (rev/min) at `t_s`; after a step, the value after it."""
        if t_s <= self._times[0]:
            return self.points[0][1]
        if t_s >= self._times[-1]:
            return self.points[-1][1]
        i = bisect.bisect_right(self._times, t_s)
        (t0, v0), (t1, v1) = self.points[i - 1], self.points[i]
        return v1 if t1 == t0 else v0 + (v1 - v0) * (t_s - t0) / (t1 - t0)


def linear(start_rpm: float, end_rpm: float, duration_s: float) -> SpeedProfile:
    """Return a linear ramp from `start_rpm` to `end_rpm` over `duration_s`."""
    return SpeedProfile([(0.0, start_rpm), (duration_s, end_rpm)])


def steps(speeds_rpm: Sequence[float], hold_s: float) -> SpeedProfile:
    """Return a staircase: each speed held `hold_s` seconds, jumping between them."""
    if not hold_s > 0.0:
        raise ValueError(f'hold = {hold_s!r} s is invalid: must be > 0')
    points: List[Tuple[float, float]] = []
    for i, v in enumerate(speeds_rpm):
        points += [(i * hold_s, v), ((i + 1) * hold_s, v)]
    return SpeedProfile(points)


def parse_point(text: str) -> Tuple[float, float]:
    """Parse 'time:rpm' (e.g. '5:1500') into a (time s, speed rev/min) pair."""
    try:
        t, v = text.split(':')
        return float(t), float(v)
    except ValueError:
        raise argparse.ArgumentTypeError(f'point {text!r} is invalid: must be time:rpm, '
                                         'e.g. 5:1500') from None


def load_points(path: str) -> List[Tuple[float, float]]:
    """Read (time, rpm) points from YAML: a list of pairs, or a mapping with `points`."""
    data = yaml.safe_load(Path(path).read_text())
    if isinstance(data, dict):
        data = data.get('points')
    if not isinstance(data, list) or not all(isinstance(p, (list, tuple)) and len(p) == 2
                                             for p in data):
        raise ValueError(f'{path}: must hold a list of [time_s, rpm] pairs (or points: [...])')
    return [(p[0], p[1]) for p in data]


def build_parser() -> argparse.ArgumentParser:
    """Return the command-line parser of speed_ramp."""
    parser = argparse.ArgumentParser(prog='speed_ramp', description=__doc__.split('\n\n')[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--rate', type=float, default=20.0,
                        help='publishing rate, Hz (default 20)')
    parser.add_argument('--topic', default='speed_cmd', help='topic (default speed_cmd)')
    parser.add_argument('--wait', type=float, default=5.0,
                        help='wall seconds to wait for a subscriber before starting anyway '
                        '(default 5)')
    sub = parser.add_subparsers(dest='kind', required=True)
    p = sub.add_parser('linear', help='linear ramp')
    p.add_argument('--start', type=float, required=True, help='start speed, rev/min')
    p.add_argument('--end', type=float, required=True, help='end speed, rev/min')
    p.add_argument('--duration', type=float, required=True, help='ramp time, s')
    p = sub.add_parser('steps', help='a staircase of speeds')
    p.add_argument('--speeds', type=float, nargs='+', required=True, help='rev/min each')
    p.add_argument('--hold', type=float, required=True, help='time on each speed, s')
    p = sub.add_parser('points', help='(time, rpm) points, linear between them')
    p.add_argument('points', type=parse_point, nargs='+', help='time:rpm, e.g. 5:1500')
    p = sub.add_parser('file', help='(time, rpm) points from a YAML file')
    p.add_argument('path', help='YAML file: [[t, rpm], ...] or {points: [[t, rpm], ...]}')
    return parser


def profile_from_args(args: argparse.Namespace) -> SpeedProfile:
    """Build the SpeedProfile the parsed command line asks for."""
    if args.kind == 'linear':
        return linear(args.start, args.end, args.duration)
    if args.kind == 'steps':
        return steps(args.speeds, args.hold)
    if args.kind == 'points':
        return SpeedProfile(args.points)
    return SpeedProfile(load_points(args.path))


class SpeedRampNode(Node):
    """Publish a SpeedProfile to speed_cmd at a fixed rate on the node clock."""

    def __init__(self, profile: SpeedProfile, rate_hz: float, topic: str = 'speed_cmd',
                 wait_s: float = 5.0):
        """
        Publish `profile` at `rate_hz` once `topic` has a subscriber.

        The profile's time 0 is the first tick with a subscriber matched, or the first
        after `wait_s` wall seconds without one.
        """
        super().__init__('speed_ramp')
        if not rate_hz > 0.0:
            raise ValueError(f'rate = {rate_hz!r} Hz is invalid: must be > 0')
        self.profile = profile
        self.done = False
        self._start_ns: Optional[int] = None
        self._wait_until = time.monotonic() + wait_s
        self._pub = self.create_publisher(Float64, topic,
                                          QoSProfile(depth=10,
                                                     reliability=ReliabilityPolicy.RELIABLE))
        self.create_timer(1.0 / rate_hz, self._on_timer)

    def _on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds
        if self._start_ns is None:
            if self._pub.get_subscription_count() == 0 and time.monotonic() < self._wait_until:
                return
            self._start_ns = now
        t = (now - self._start_ns) / NS_PER_S
        self._pub.publish(Float64(data=self.profile.speed_at(t)))
        if t >= self.profile.duration_s:
            self.done = True

    def wait_delivered(self, timeout_s: float = ACK_TIMEOUT_S) -> bool:
        """Wait until every subscriber has acknowledged what was published; False on timeout."""
        # A sample dropped by the transport is resent only while the writer lives, so
        # exiting right after the last publish could lose the profile's end speed.
        # Readers acknowledge on the writer's heartbeat (every 3 s in Fast DDS).
        return self._pub.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * NS_PER_S)))


def main(args=None) -> int:
    """Run speed_ramp: parse the profile, publish it, exit 0 at its end."""
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    parsed = build_parser().parse_args(argv)
    try:
        profile = profile_from_args(parsed)
    except (ValueError, OSError) as err:
        print(f'speed_ramp: {err}', file=sys.stderr)
        return 2
    init_interruptible(args)
    node = None
    try:
        node = SpeedRampNode(profile, parsed.rate, parsed.topic, parsed.wait)
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
        if node.done and not node.wait_delivered():
            node.get_logger().warning('the last speed command was not acknowledged within '
                                      f'{ACK_TIMEOUT_S:g} s')
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as err:
        print(f'speed_ramp: {err}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
