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

"""NodeRecording in a real node process (the stand-in publisher): round trip, kill, errors."""

import signal

import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rotor_bearing_sim.node.blocks import ns_from_stamp
from rotor_bearing_sim.recording.reader import open_recording, RecordingReadError
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger
from test_recording_helpers import (decode_block, Listener, readable_message_count,
                                    start_fake_node, stop_process, wait_for)

DOMAIN_ID = 61
TOPICS = {'/vibration': (PointCloud2, QoSProfile(depth=100)),
          '/contact_forces': (PointCloud2, QoSProfile(
              depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)),
          '/recording_status': (String, QoSProfile(depth=10))}

pytestmark = pytest.mark.ros


@pytest.fixture
def listener():
    """Subscribe the fake node's topics on this module's domain."""
    node = Listener(DOMAIN_ID, TOPICS)
    yield node
    node.close()


def test_round_trip_sigint(tmp_path, listener):
    """SIGINT finishes the file: every block, contiguous, equal to what a subscriber got."""
    path = tmp_path / 'run.mcap'
    proc = start_fake_node(DOMAIN_ID, '-p', 'record_path:=%s' % path,
                           log_path=tmp_path / 'node.log')
    try:
        assert wait_for(lambda: listener.count('/vibration') >= 40, 20.0)
        pub = listener.node.create_publisher(Float64, '/speed_cmd', 10)
        assert wait_for(lambda: pub.get_subscription_count() > 0, 10.0)
        pub.publish(Float64(data=2500.0))
        assert wait_for(lambda: _has_command(path), 10.0)
    finally:
        assert stop_process(proc, signal.SIGINT) == 0
    rec = open_recording(path)
    assert rec.recovery.complete, rec.recovery.describe()
    stamps = rec.table('/vibration')['stamp_s']
    block_stamps = np.unique(stamps)
    n_blocks = rec.message_count('/vibration')
    np.testing.assert_allclose(block_stamps, np.arange(n_blocks) * 0.01, atol=1e-9)
    v = rec.vibration()
    np.testing.assert_allclose(np.diff(v['t']), 5e-5, rtol=1e-6)
    live = listener.messages('/vibration')
    assert len(live) >= 40 and n_blocks >= len(live)
    first = int(round(ns_from_stamp(live[0].header.stamp) / 1e7))
    for msg in live:
        stamp_ns = ns_from_stamp(msg.header.stamp)
        k = int(round(stamp_ns / 1e7))
        table = decode_block(msg)
        rows = slice(200 * k, 200 * (k + 1))
        np.testing.assert_array_equal(v['ay'][rows], table[:, 6])
        np.testing.assert_array_equal(v['t'][rows], stamp_ns * 1e-9 + table[:, 0])
    assert k - first + 1 == len(live)  # the reliable subscription saw each block once
    forces = rec.contact_forces()
    assert forces['q'].shape == (100 * rec.message_count('/contact_forces'), 4)
    assert [c['value'] for c in rec.commands] == [2500.0]
    assert rec.parameters['n_rollers'] == 4


def _has_command(path) -> bool:
    try:
        return bool(open_recording(path, warn=False).commands)
    except RecordingReadError:
        return False


def test_sigkill_keeps_closed_chunks(tmp_path, listener):
    """After SIGKILL, every block up to the last closed chunk is in the file."""
    path = tmp_path / 'killed.mcap'
    proc = start_fake_node(DOMAIN_ID, '-p', 'record_path:=%s' % path,
                           log_path=tmp_path / 'node.log')
    try:
        assert wait_for(lambda: readable_message_count(path, '/vibration') >= 150, 20.0)
        seen = readable_message_count(path, '/vibration')
    finally:
        proc.kill()
        proc.wait(10)
    rec = open_recording(path)
    assert not rec.recovery.complete
    assert 'recovered' in rec.recovery.describe()
    n = rec.message_count('/vibration')
    assert n >= seen
    stamps = np.unique(rec.table('/vibration')['stamp_s'])
    np.testing.assert_allclose(stamps, np.arange(n) * 0.01, atol=1e-9)
    assert rec.parameters['n_rollers'] == 4  # the run record written at start survives


def test_unwritable_path_node_keeps_publishing(tmp_path, listener):
    """A record path that cannot be created: the error is logged, the node goes on."""
    blocker = tmp_path / 'not_a_directory'
    blocker.write_text('a file where a directory should be')
    log = tmp_path / 'node.log'
    proc = start_fake_node(DOMAIN_ID, '-p', 'record_path:=%s/run.mcap' % blocker,
                           log_path=log)
    try:
        assert wait_for(lambda: listener.count('/recording_status') >= 1, 20.0)
        before = listener.count('/vibration')
        assert wait_for(lambda: listener.count('/vibration') >= before + 20, 10.0)
        status = listener.messages('/recording_status')[-1].data
        assert "'recording': 'off'" in status and 'cannot write recording' in status
    finally:
        assert stop_process(proc, signal.SIGTERM) == 0
    text = log.read_text()
    assert 'recording stopped: cannot write recording' in text and 'Traceback' not in text


def test_services_start_stop_topic_subset(tmp_path, listener):
    """~/start_recording and ~/stop_recording record a contiguous span of a chosen topic."""
    proc = start_fake_node(DOMAIN_ID, '-p', 'record_topics:=[vibration]',
                           log_path=tmp_path / 'node.log', cwd=tmp_path)
    proc_cwd_path = None
    try:
        assert wait_for(lambda: listener.count('/vibration') >= 10, 20.0)
        response = listener.call(Trigger, '/fake_bearing/start_recording')
        assert response is not None and response.success, response
        proc_cwd_path = response.message.split('recording to ', 1)[1]
        again = listener.call(Trigger, '/fake_bearing/start_recording')
        assert not again.success and 'already recording' in again.message
        assert wait_for(lambda: readable_message_count(proc_cwd_path, '/vibration') >= 30, 10.0)
        response = listener.call(Trigger, '/fake_bearing/stop_recording')
        assert response.success, response.message
    finally:
        assert stop_process(proc, signal.SIGINT) == 0
    assert proc_cwd_path.startswith(str(tmp_path))
    rec = open_recording(proc_cwd_path)
    assert rec.recovery.complete
    assert rec.topics == ['/vibration']
    stamps = np.unique(rec.table('/vibration')['stamp_s'])
    assert stamps[0] > 0.0
    np.testing.assert_allclose(np.diff(stamps), 0.01, atol=1e-9)
