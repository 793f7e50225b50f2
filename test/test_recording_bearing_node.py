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

"""Recording from the real bearing node: round trip, independent decoder, SIGKILL, errors."""

import signal
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rclpy.qos import QoSProfile
from rotor_bearing_sim.node.blocks import ns_from_stamp
from rotor_bearing_sim.recording.reader import open_recording
from rotor_bearing_sim.recording.schema import message_definition
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64
from test_recording_helpers import (decode_block, Listener, readable_message_count, ros_env,
                                    stop_process, wait_for)

DOMAIN_ID = 63
VIB, FORCES = '/vibration', '/contact_forces'

pytestmark = pytest.mark.ros


@pytest.fixture
def listener():
    """Subscribe the node's block topics (reliable, as the node offers)."""
    node = Listener(DOMAIN_ID, {VIB: (PointCloud2, QoSProfile(depth=200)),
                                FORCES: (PointCloud2, QoSProfile(depth=200)),
                                '/diagnostics': (DiagnosticArray, QoSProfile(depth=50))})
    yield node
    node.close()


def _start_node(tmp_path, *ros_args):
    log = open(tmp_path / 'node.log', 'w')
    cmd = [sys.executable, '-m', 'rotor_bearing_sim.node.bearing_node', '--ros-args']
    return subprocess.Popen(cmd + list(ros_args), env=ros_env(DOMAIN_ID), stdout=log,
                            stderr=subprocess.STDOUT, cwd=tmp_path)


def _check_contiguous(rec, topic, step_s):
    table = rec.table(topic)
    stamps = np.unique(table['stamp_s'])
    assert len(stamps) == rec.message_count(topic)
    np.testing.assert_allclose(np.diff(stamps), np.diff(stamps)[0], atol=1e-9)
    np.testing.assert_allclose(np.diff(table['t']), step_s, rtol=1e-6)


def test_round_trip_sigint_equal_to_live(tmp_path, listener):
    """Every block the node published is in the file, equal to what a subscriber received."""
    path = tmp_path / 'run.mcap'
    proc = _start_node(tmp_path, '-p', 'record_path:=%s' % path)
    try:
        assert wait_for(lambda: listener.count(VIB) >= 100, 30.0)
        pub = listener.node.create_publisher(Float64, '/speed_cmd', 10)
        assert wait_for(lambda: pub.get_subscription_count() > 0, 10.0)
        pub.publish(Float64(data=2000.0))
        assert wait_for(lambda: readable_message_count(path, '/speed_cmd') >= 1, 10.0)
        assert wait_for(lambda: listener.count(VIB) >= 150, 10.0)
    finally:
        assert stop_process(proc, signal.SIGINT) == 0
    rec = open_recording(path)
    assert rec.recovery.complete, rec.recovery.describe()
    _check_contiguous(rec, VIB, 5e-5)
    _check_contiguous(rec, FORCES, 1e-4)
    vib = rec.table(VIB)
    by_stamp = {}
    stamps_ns = np.round(vib['stamp_s'] * 1e9).astype(np.int64)
    starts = np.flatnonzero(np.r_[True, np.diff(stamps_ns) != 0])
    for i, start in enumerate(starts):
        end = starts[i + 1] if i + 1 < len(starts) else len(stamps_ns)
        by_stamp[int(stamps_ns[start])] = (start, end)
    live = listener.messages(VIB)
    assert len(live) >= 150
    live_ns = [ns_from_stamp(m.header.stamp) for m in live]
    missing = [ns for ns in live_ns if ns not in by_stamp]
    assert not missing, 'blocks published but not recorded, stamps (ns): %s' % missing
    for msg, stamp_ns in zip(live, live_ns):
        start, end = by_stamp[stamp_ns]
        table = decode_block(msg)
        for column, name in enumerate(('t', 'x', 'y', 'vx', 'vy', 'ax', 'ay')):
            expected = table[:, column] + (stamp_ns * 1e-9 if name == 't' else 0.0)
            np.testing.assert_array_equal(vib[name][start:end], expected)
    forces = rec.contact_forces()
    assert forces['q'].shape[1] == rec.parameters['n_rollers']
    assert [c['value'] for c in rec.commands] == [2000.0]
    assert rec.parameters['speed_rpm'] > 0


def test_independent_decoder_and_rosbag2_schemas(tmp_path):
    """SIGTERM finishes the file; mcap-ros2-support decodes every channel; rosbag2 schemas."""
    path = tmp_path / 'short.mcap'
    proc = _start_node(tmp_path, '-p', 'record_path:=%s' % path)
    try:
        assert wait_for(lambda: readable_message_count(path, VIB) >= 30
                        and readable_message_count(path, '/diagnostics') >= 1, 30.0)
    finally:
        stop_process(proc, signal.SIGTERM)  # exit code: the node's business (test_node_*)
    assert open_recording(path).recovery.complete
    counts = {}
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
        for schema in summary.schemas.values():
            assert schema.encoding == 'ros2msg'
            assert schema.data.decode() == message_definition(schema.name), schema.name
        for channel in summary.channels.values():
            assert channel.message_encoding == 'cdr'
            assert channel.metadata['offered_qos_profiles'].startswith('- history: ')
        for _, channel, _, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            assert decoded is not None
    assert set(counts) == {c.topic for c in summary.channels.values()}
    assert counts == {summary.channels[k].topic: v
                      for k, v in summary.statistics.channel_message_counts.items()}


def test_sigkill_keeps_closed_chunks(tmp_path):
    """SIGKILL while recording: everything up to the last closed chunk is readable."""
    path = tmp_path / 'killed.mcap'
    proc = _start_node(tmp_path, '-p', 'record_path:=%s' % path)
    try:
        assert wait_for(lambda: readable_message_count(path, VIB) >= 150, 30.0)
        seen = readable_message_count(path, VIB)
    finally:
        proc.kill()
        proc.wait(10)
    rec = open_recording(path)
    assert not rec.recovery.complete and 'recovered' in rec.recovery.describe()
    assert rec.message_count(VIB) >= seen
    _check_contiguous(rec, VIB, 5e-5)
    assert rec.parameters['n_rollers'] >= 3


@pytest.mark.parametrize('case', ['directory_is_a_file', 'file_exists'])
def test_unwritable_path_node_keeps_simulating(tmp_path, listener, case):
    """Recording to a path that cannot be created: error logged and in diagnostics, blocks on."""
    blocker = tmp_path / 'plain_file'
    blocker.write_text('not a directory, or an earlier recording')
    path = blocker / 'run.mcap' if case == 'directory_is_a_file' else blocker
    proc = _start_node(tmp_path, '-p', 'record_path:=%s' % path)
    try:
        assert wait_for(lambda: listener.count(VIB) >= 20, 30.0)
        before = listener.count(VIB)
        assert wait_for(lambda: listener.count(VIB) >= before + 50, 20.0)
        assert wait_for(lambda: listener.count('/diagnostics') >= 1, 20.0)
        values = {kv.key: kv.value for msg in listener.messages('/diagnostics')
                  for status in msg.status for kv in status.values}
        assert 'cannot write recording' in values['recording_error']
        assert values['recording'] == 'off'
    finally:
        assert stop_process(proc, signal.SIGINT) == 0
    log = (tmp_path / 'node.log').read_text()
    assert 'recording stopped: cannot write recording' in log
    assert 'Traceback' not in log
    assert blocker.read_text() == 'not a directory, or an earlier recording'
    if case == 'file_exists':
        assert 'refusing to overwrite' in values['recording_error']
