# Copyright 2026 rotor_bearing_sim developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
mcap_replay against a live subscriber: content, order, timing, loop, offset, damage.

Timing tolerance (stated), at --rate 1 and --rate 4: the schedule is the recorded time
offset / rate, placed at the median arrival offset; 95 % of the messages arrive within
TIMING_TOLERANCE_S of it (a descheduled listener or a late first delivery on a busy machine
may delay a few), and the arrivals advance at the playback rate within RATE_TOLERANCE.
"""

import signal
import subprocess
import sys

from mcap_ros2.writer import Writer as Ros2Writer
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from rotor_bearing_sim.recording.reader import MessageStream
from rotor_bearing_sim.recording.recorder import Recorder
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64, String
from test_recording_helpers import (block_message, FORCE_FIELDS, FORCE_RATE_HZ, Listener,
                                    ros_env, stop_process, VIBRATION_FIELDS, VIBRATION_RATE_HZ,
                                    wait_for)

DOMAIN_ID = 62
N_BLOCKS = 100   # 1 s of sim time in 10 ms blocks
TIMING_TOLERANCE_S = 0.05
RATE_TOLERANCE = 0.01   # relative, least-squares slope of arrival against schedule
VIB, FORCES, CMD = '/bearing/vibration', '/bearing/contact_forces', '/bearing/speed_cmd'
VIB_QOS = QoSProfile(depth=200)
FORCE_QOS = QoSProfile(depth=200, reliability=ReliabilityPolicy.BEST_EFFORT)
TYPES = {VIB: PointCloud2, FORCES: PointCloud2, CMD: Float64, '/clock': Clock}
SUBSCRIBED = {VIB: (PointCloud2, QoSProfile(depth=1000)),
              FORCES: (PointCloud2, QoSProfile(depth=1000,
                                               reliability=ReliabilityPolicy.BEST_EFFORT)),
              CMD: (Float64, QoSProfile(depth=100))}

pytestmark = pytest.mark.ros


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """Record 1 s of blocks on two topics and two commands."""
    path = tmp_path_factory.mktemp('replay') / 'run.mcap'
    recorder = Recorder(str(path), {VIB: (PointCloud2, VIB_QOS), FORCES: (PointCloud2, FORCE_QOS)},
                        dict, '0', chunk_period_s=0.0)  # many small chunks
    recorder.start()
    for k in range(N_BLOCKS):
        vib, stamp_ns, _ = block_message(VIBRATION_FIELDS, VIBRATION_RATE_HZ, k)
        forces, _, _ = block_message(FORCE_FIELDS, FORCE_RATE_HZ, k)
        recorder.record(VIB, vib, stamp_ns + 10_000_000)
        recorder.record(FORCES, forces, stamp_ns + 10_000_000)
        if k in (20, 70):
            recorder.record_command(CMD, Float64(data=float(k)), stamp_ns)
    recorder.stop()
    return path


@pytest.fixture
def listener():
    """Subscribe (serialized) to the recorded topics and /clock."""
    node = Listener(DOMAIN_ID, dict(SUBSCRIBED, **{'/clock': (Clock, QoSProfile(depth=100))}),
                    raw=True)
    yield node
    node.close()


def _replay(path, *args, wait=True):
    cmd = [sys.executable, '-m', 'rotor_bearing_sim.recording.replay', str(path)] + list(args)
    if wait:
        cmd.append('--wait-for-subscribers')
    return subprocess.Popen(cmd, env=ros_env(DOMAIN_ID), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _recorded(path, topics=None):
    """Return (topic, log time, message) of a file, messages deserialized."""
    return [(c.topic, t, deserialize_message(payload, TYPES[c.topic]))
            for c, t, _, payload in MessageStream(path, topics)]


def _received(listener, topic):
    """Return the messages a raw listener got, deserialized (padding bytes may differ)."""
    return [deserialize_message(m, TYPES.get(topic, Clock)) for m in listener.messages(topic)]


def _finish(proc, timeout=30.0):
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


@pytest.mark.parametrize('rate', [1.0, 4.0])
def test_same_messages_order_and_timing(recording, listener, rate):
    """Every message arrives, byte for byte, in recorded order, on schedule / rate."""
    expected = _recorded(recording)
    proc = _replay(recording, '--rate', str(rate))
    code, _, err = _finish(proc)
    assert code == 0, err
    assert 'acknowledged' not in err       # the subscribers acknowledged before the exit
    reliable = [p for t, _, p in expected if t != FORCES]
    assert wait_for(lambda: listener.count(VIB) + listener.count(CMD) >= len(reliable), 10.0)
    for topic in (VIB, CMD):
        assert _received(listener, topic) == [p for t, _, p in expected if t == topic], topic
    # forces were recorded best effort and are replayed so: what arrives is in order
    sent = [p for t, _, p in expected if t == FORCES]
    got = _received(listener, FORCES)
    stamps = [m.header.stamp.nanosec for m in got]
    assert got and stamps == sorted(stamps) and all(m in sent for m in got)
    # timing: arrival offsets against recorded offsets / rate, one reliable topic
    times = np.array([t for topic, t, _ in expected if topic == VIB], dtype=float) * 1e-9
    arrivals = np.array(listener.arrivals(VIB))
    schedule = (times - times[0]) / rate
    offsets = arrivals - schedule
    lateness = np.abs(offsets - np.median(offsets))
    assert np.percentile(lateness, 95) < TIMING_TOLERANCE_S, np.sort(lateness)[-10:]
    slope = np.polyfit(schedule, arrivals, 1)[0]
    assert abs(slope - 1.0) < RATE_TOLERANCE, slope


def test_start_offset_and_topics(recording, listener):
    """--start-offset skips the first 0.5 s of recorded time; --topics filters."""
    expected = _recorded(recording, [VIB])
    first = expected[0][1]
    kept = [p for _, t, p in expected if t >= first + 500_000_000]
    proc = _replay(recording, '--rate', '4', '--start-offset', '0.5', '--topics', VIB)
    code, _, err = _finish(proc)
    assert code == 0, err
    assert wait_for(lambda: listener.count(VIB) >= len(kept), 10.0)
    assert _received(listener, VIB) == kept
    assert listener.count(FORCES) == 0 and listener.count(CMD) == 0


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT])
def test_loop_recorded_qos_and_signals(recording, listener, sig):
    """--loop plays again and again with the recorded QoS; SIGINT/SIGTERM exit 0."""
    expected = _recorded(recording, [VIB])
    expected = [p for _, _, p in expected]
    proc = _replay(recording, '--rate', '8', '--loop')
    try:
        assert wait_for(lambda: listener.count(VIB) >= 2 * len(expected) + 5, 20.0)
        offered = {t: listener.node.get_publishers_info_by_topic(t) for t in (VIB, FORCES)}
    finally:
        code = stop_process(proc, sig)
        _, err = proc.communicate()
    assert code == 0 and 'Traceback' not in err, err
    assert offered[VIB][0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert offered[FORCES][0].qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    # (history depth is not visible through discovery: DDS does not announce it)
    got = _received(listener, VIB)
    assert got[:len(expected)] == expected
    assert got[len(expected):2 * len(expected)] == expected


def test_clock_from_recorded_times(recording, listener):
    """--clock publishes /clock within the recorded time range, never going back."""
    proc = _replay(recording, '--rate', '2', '--clock', '50', '--topics', VIB)
    code, _, err = _finish(proc)
    assert code == 0, err
    assert wait_for(lambda: listener.count('/clock') >= 10, 5.0)
    clocks = [m.clock for m in _received(listener, '/clock')]
    ns = np.array([c.sec * 1_000_000_000 + c.nanosec for c in clocks])
    times = [t for _, t, _ in _recorded(recording, [VIB])]
    assert np.all(np.diff(ns) >= 0)
    assert ns[0] >= times[0] and ns[-1] <= times[-1]


def test_truncated_file_plays_what_it_holds(recording, listener, tmp_path):
    """A cut file plays its complete chunks, warns, exits 0; no traceback."""
    data = recording.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])
    expected = _recorded(cut)
    assert 0 < len(expected) < len(_recorded(recording))
    proc = _replay(cut, '--rate', '4')
    code, _, err = _finish(proc)
    assert code == 0, err
    assert 'unfinished file: recovered' in err and 'Traceback' not in err
    vib = [p for t, _, p in expected if t == VIB]
    assert wait_for(lambda: listener.count(VIB) >= len(vib), 10.0)
    assert _received(listener, VIB) == vib


@pytest.mark.parametrize('content', [b'garbage, not mcap', b''])
def test_unreadable_file_one_line_error(tmp_path, content):
    """A file that is not MCAP: exit 1 and one error line naming it, no traceback."""
    path = tmp_path / 'bad.mcap'
    path.write_bytes(content)
    code, _, err = _finish(_replay(path, wait=False))
    assert code == 1
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and 'bad.mcap' in lines[0] and 'Traceback' not in err


def test_negative_ack_timeout_is_refused(recording):
    """--ack-timeout below 0: exit 1, one line naming the value and the limit."""
    code, _, err = _finish(_replay(recording, '--ack-timeout', '-1', wait=False))
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 1 and lines == ['mcap_replay: error: --ack-timeout -1.0 must be >= 0 s']


def test_plays_foreign_ros2_mcap(tmp_path):
    """A file by mcap-ros2-support (no QoS metadata, one type not installed) plays the rest."""
    path = tmp_path / 'foreign.mcap'
    with open(path, 'wb') as stream:
        writer = Ros2Writer(stream)
        schema = writer.register_msgdef('std_msgs/msg/String', 'string data\n')
        unknown = writer.register_msgdef('no_such_msgs/msg/Thing', 'int32 value\n')
        for i in range(20):
            writer.write_message('/chatter', schema, {'data': 'hello %d' % i},
                                 log_time=i * 10_000_000, publish_time=i * 10_000_000)
            writer.write_message('/thing', unknown, {'value': i},
                                 log_time=i * 10_000_000, publish_time=i * 10_000_000)
        writer.finish()
    node = Listener(DOMAIN_ID, {'/chatter': (String, QoSProfile(depth=100))})
    try:
        code, _, err = _finish(_replay(path, '--rate', '4'))
        assert code == 0, err
        assert "skipping topic '/thing'" in err and 'no_such_msgs/msg/Thing' in err
        assert wait_for(lambda: node.count('/chatter') >= 20, 10.0)
        expected = ['hello %d' % i for i in range(20)]
        assert [m.data for m in node.messages('/chatter')] == expected
    finally:
        node.close()
