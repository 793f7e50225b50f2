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

"""Storage-layer tests: writer, recorder and reader round trips, truncation, errors."""

import os
import subprocess
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rotor_bearing_sim.recording.reader import (open_recording, RecordingReadError,
                                                UnfinishedRecordingWarning)
from rotor_bearing_sim.recording.recorder import qos_yaml, Recorder
from rotor_bearing_sim.recording.replay import qos_from_metadata
from rotor_bearing_sim.recording.schema import DELIMITER, message_definition
from rotor_bearing_sim.recording.writer import RecordingIOError
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64
from test_recording_helpers import (block_message, FORCE_FIELDS, FORCE_RATE_HZ,
                                    readable_message_count, VIBRATION_FIELDS,
                                    VIBRATION_RATE_HZ, wait_for)
import yaml

N_BLOCKS = 120
SHARE = os.path.join(sys.prefix, 'share')


def _msg_file(pkg: str, name: str) -> str:
    with open(os.path.join(SHARE, pkg, 'msg', name + '.msg'), 'rb') as stream:
        return stream.read().decode('utf-8')


def _record(path, n_blocks=N_BLOCKS, commands=(), stop=True, **kwargs):
    """Record n_blocks vibration and force blocks; return (recorder, vib tables, force tables)."""
    topics = {'/bearing/vibration': (PointCloud2, QoSProfile(depth=50)),
              '/bearing/contact_forces': (PointCloud2, QoSProfile(
                  depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))}
    recorder = Recorder(str(path), topics, lambda: {'speed_rpm': 1500.0, 'n_rollers': 4},
                        '9.9.9', **kwargs)
    recorder.start()
    vib_tables, force_tables = [], []
    for k in range(n_blocks):
        vib, stamp_ns, vib_table = block_message(VIBRATION_FIELDS, VIBRATION_RATE_HZ, k)
        forces, _, force_table = block_message(FORCE_FIELDS, FORCE_RATE_HZ, k,
                                               rng=np.random.default_rng(1000 + k))
        recorder.record('/bearing/vibration', vib, stamp_ns + 10_000_000)
        recorder.record('/bearing/contact_forces', forces, stamp_ns + 10_000_000)
        vib_tables.append((stamp_ns, vib_table))
        force_tables.append((stamp_ns, force_table))
        for at, value in commands:
            if at == k:
                recorder.record_command('/bearing/speed_cmd', Float64(data=value), stamp_ns)
    if stop:
        recorder.stop()
    return recorder, vib_tables, force_tables


def _expected(tables):
    t = np.concatenate([stamp * 1e-9 + table[:, 0] for stamp, table in tables])
    return t, np.concatenate([table for _, table in tables])


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """Record one file with blocks and two commands."""
    path = tmp_path_factory.mktemp('rec') / 'run.mcap'
    recorder, vib, forces = _record(path, commands=[(10, 2000.0), (50, 3000.0)])
    assert recorder.error is None
    return path, vib, forces


def test_header_schema_is_rosbag2_text():
    """Header's schema is its .msg, the delimiter, 'MSG: builtin_interfaces/Time', Time.msg."""
    expected = (_msg_file('std_msgs', 'Header') + '\n' + '=' * 80 + '\n' +
                'MSG: builtin_interfaces/Time\n' + _msg_file('builtin_interfaces', 'Time'))
    assert message_definition('std_msgs/msg/Header') == expected


def test_pointcloud2_schema_order_and_comments_kept():
    """Nested types come depth first in sorted order, .msg files verbatim (comments kept)."""
    text = message_definition('sensor_msgs/msg/PointCloud2')
    expected = (_msg_file('sensor_msgs', 'PointCloud2') +
                '\n' + DELIMITER + 'MSG: sensor_msgs/PointField\n' +
                _msg_file('sensor_msgs', 'PointField') +
                '\n' + DELIMITER + 'MSG: std_msgs/Header\n' + _msg_file('std_msgs', 'Header') +
                '\n' + DELIMITER + 'MSG: builtin_interfaces/Time\n' +
                _msg_file('builtin_interfaces', 'Time'))
    assert text == expected
    assert '# This message holds a collection of N-dimensional points' in text


def test_round_trip_vibration_and_forces(recorded):
    """Every block comes back: values equal, absolute t continuous, forces per roller."""
    path, vib, forces = recorded
    rec = open_recording(path)
    assert rec.recovery.complete, rec.recovery.describe()
    assert rec.profile == 'ros2'
    v = rec.vibration()
    t, table = _expected(vib)
    np.testing.assert_array_equal(v['t'], t)
    for i, name in enumerate(VIBRATION_FIELDS[1:], start=1):
        np.testing.assert_array_equal(v[name], table[:, i])
    assert np.all(np.diff(v['t']) > 0)
    np.testing.assert_allclose(np.diff(v['t']), 1.0 / VIBRATION_RATE_HZ, rtol=1e-6)
    f = rec.contact_forces()
    t, table = _expected(forces)
    np.testing.assert_array_equal(f['t'], t)
    assert f['q'].shape == (len(t), 4)
    np.testing.assert_array_equal(f['q'], table[:, 2:])
    np.testing.assert_array_equal(f['cage_angle'], table[:, 1])
    assert rec.message_count('/bearing/vibration') == N_BLOCKS


def test_commands_parameters_version(recorded):
    """The run record holds parameters, version and the command history with sim times."""
    rec = open_recording(recorded[0])
    assert rec.parameters == {'speed_rpm': 1500.0, 'n_rollers': 4}
    assert rec.package_version == '9.9.9'
    assert [(c['sim_time_ns'], c['value']) for c in rec.commands] == [
        (100_000_000, 2000.0), (500_000_000, 3000.0)]
    np.testing.assert_array_equal(rec.log_times_ns('/bearing/speed_cmd'),
                                  [100_000_000, 500_000_000])


def test_rosbag2_metadata_record(recorded):
    """The 'rosbag2' record holds BagMetadata v9 with per-topic counts and QoS."""
    with open(recorded[0], 'rb') as stream:
        reader = make_reader(stream)
        records = {m.name: m.metadata for m in reader.iter_metadata()}
        summary = reader.get_summary()
    bag = yaml.safe_load(records['rosbag2']['serialized_metadata'])
    assert bag['version'] == 9 and bag['storage_identifier'] == 'mcap'
    assert bag['message_count'] == 2 * N_BLOCKS + 2 == summary.statistics.message_count
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in bag['topics_with_message_count']}
    assert counts == {'/bearing/vibration': N_BLOCKS, '/bearing/contact_forces': N_BLOCKS,
                      '/bearing/speed_cmd': 2}
    topic = bag['topics_with_message_count'][1]['topic_metadata']
    assert topic['offered_qos_profiles'][0]['reliability'] == 'best_effort'
    assert topic['type_description_hash'].startswith('RIHS01_')
    assert summary.chunk_indexes and all(c.compression == 'zstd' for c in summary.chunk_indexes)
    assert all(c.message_index_offsets for c in summary.chunk_indexes)


def test_independent_decoder_reads_every_channel(recorded):
    """mcap-ros2-support's DecoderFactory decodes every message of every channel."""
    path, vib, _ = recorded
    counts = {}
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == '/bearing/vibration' and counts[channel.topic] == 3:
                data = np.frombuffer(bytes(decoded.data), '<f8').reshape(-1, 7)
                np.testing.assert_array_equal(data, vib[2][1])
                assert decoded.header.stamp.nanosec == vib[2][0]
            if channel.topic == '/bearing/speed_cmd':
                assert decoded.data in (2000.0, 3000.0)
    assert counts == {'/bearing/vibration': N_BLOCKS, '/bearing/contact_forces': N_BLOCKS,
                      '/bearing/speed_cmd': 2}


def test_qos_metadata_round_trip():
    """offered_qos_profiles text parses back into the same policies."""
    qos = QoSProfile(depth=7, reliability=ReliabilityPolicy.BEST_EFFORT,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    text = qos_yaml(qos)
    assert text.startswith('- history: keep_last\n  depth: 7\n  reliability: best_effort\n')
    back = qos_from_metadata(text)
    assert (back.depth, back.reliability, back.durability) == (
        7, ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.mark.parametrize('fraction', [0.25, 0.5, 0.9, 0.999])
def test_truncated_file_reads_up_to_last_chunk(tmp_path, fraction):
    """A cut file gives a prefix of the blocks, says it is unfinished, never raises otherwise."""
    path = tmp_path / 'full.mcap'
    _, vib, _ = _record(path, n_blocks=300, chunk_period_s=0.0)
    data = path.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:int(len(data) * fraction)])
    rec = open_recording(cut)
    assert not rec.recovery.complete
    assert 'recovered' in rec.recovery.describe()
    v = rec.vibration() if rec.message_count('/bearing/vibration') else {'t': np.array([])}
    t, table = _expected(vib)
    n = len(v['t'])
    assert n % 200 == 0
    np.testing.assert_array_equal(v['t'], t[:n])
    if n:
        np.testing.assert_array_equal(v['ay'], table[:n, 6])
    full = open_recording(path).message_count('/bearing/vibration')
    assert rec.message_count('/bearing/vibration') <= full


def test_corrupt_chunk_stops_before_it(tmp_path):
    """Damaged bytes inside a chunk: the chunks before it are read, the damage reported."""
    path = tmp_path / 'run.mcap'
    _record(path, n_blocks=200, chunk_period_s=0.0)
    data = bytearray(path.read_bytes())
    with open(path, 'rb') as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    assert len(chunks) >= 3
    target = chunks[1]
    middle = target.chunk_start_offset + target.chunk_length // 2
    data[middle:middle + 64] = bytes(64)
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(bytes(data))
    rec = open_recording(bad)
    assert not rec.recovery.complete and 'corrupt' in rec.recovery.problem
    assert rec.recovery.chunks == 1


@pytest.mark.parametrize('content', [b'', b'\x89MCAP0', b'not an mcap file at all', None])
def test_unreadable_files_raise_one_error_type(tmp_path, content):
    """Empty, short, foreign and missing files raise RecordingReadError naming the file."""
    path = tmp_path / 'x.mcap'
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(RecordingReadError, match='x.mcap'):
        open_recording(path)


def test_chunks_reach_disk_while_recording(tmp_path):
    """Without stopping, what was recorded is readable from the file within the chunk period."""
    path = tmp_path / 'live.mcap'
    recorder, _, _ = _record(path, n_blocks=50, stop=False)
    try:
        assert wait_for(lambda: readable_message_count(path, '/bearing/vibration') == 50,
                        timeout=5.0)
        with pytest.warns(UnfinishedRecordingWarning, match='recovered'):
            assert not open_recording(path).recovery.complete
    finally:
        recorder.stop()
    assert open_recording(path).recovery.complete


def test_unwritable_directory_is_one_line_error(tmp_path):
    """A recording into a missing or read-only directory fails at start with one line."""
    locked = tmp_path / 'locked'
    locked.mkdir()
    locked.chmod(0o500)
    paths = [tmp_path / 'missing' / 'a.mcap']
    if os.geteuid() != 0:  # root writes anywhere
        paths.append(locked / 'a.mcap')
    for path in paths:
        recorder = Recorder(str(path), {}, dict, '0')
        with pytest.raises(RecordingIOError) as info:
            recorder.start()
        assert str(path) in str(info.value) and '\n' not in str(info.value)
        recorder.stop()


def test_existing_file_is_never_overwritten(tmp_path):
    """A recording onto an existing file fails at start with one line; the file is untouched."""
    path = tmp_path / 'earlier.mcap'
    _record(path, n_blocks=5)
    before = path.read_bytes()
    recorder = Recorder(str(path), {}, dict, '0')
    with pytest.raises(RecordingIOError) as info:
        recorder.start()
    recorder.stop()
    message = str(info.value)
    assert str(path) in message and 'refusing to overwrite' in message and '\n' not in message
    assert path.read_bytes() == before
    assert open_recording(path).message_count('/bearing/vibration') == 5


DISK_FULL_SCRIPT = r"""
import resource, signal, sys, time
sys.path.insert(0, sys.argv[2])
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (1_500_000, 1_500_000))
from test_reader import _record
errors = []
recorder, vib, _ = _record(sys.argv[1], n_blocks=400, chunk_period_s=0.0, stop=False,
                           on_error=errors.append)
recorder.stop()
print(recorder.error)
print(len(errors))
"""


def test_full_disk_stops_recording_file_stays_readable(tmp_path):
    """A write failure (file size limit, as a full disk) stops with an error; chunks stay."""
    path = tmp_path / 'full.mcap'
    result = subprocess.run(
        [sys.executable, '-c', DISK_FULL_SCRIPT, str(path), os.path.dirname(__file__)],
        capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    error, count = result.stdout.strip().splitlines()[-2:]
    assert 'cannot write recording' in error and str(path) in error
    assert count == '1'
    rec = open_recording(path)
    assert not rec.recovery.complete
    n = rec.message_count('/bearing/vibration')
    assert 0 < n < 400
    assert len(rec.vibration()['t']) == 200 * n


def test_blocks_of_other_widths_are_decoded(tmp_path):
    """A shorter block (a flush at reset) in the stream is decoded on its own, in order."""
    path = tmp_path / 'widths.mcap'
    recorder = Recorder(str(path), {'/v': (PointCloud2, QoSProfile(depth=10))}, dict, '0')
    recorder.start()
    tables = []
    for k in range(6):
        msg, stamp_ns, table = block_message(VIBRATION_FIELDS, VIBRATION_RATE_HZ, k)
        if k == 3:  # keep 57 rows only
            table = table[:57]
            msg.width, msg.row_step = 57, 57 * msg.point_step
            msg.data = table.astype('<f8').tobytes()
        recorder.record('/v', msg, stamp_ns)
        tables.append((stamp_ns, table))
    recorder.stop()
    v = open_recording(path).vibration('/v')
    t, table = _expected(tables)
    np.testing.assert_array_equal(v['t'], t)
    np.testing.assert_array_equal(v['vx'], table[:, 3])


def test_msg_files_found_through_ament_index(monkeypatch, tmp_path):
    """With AMENT_PREFIX_PATH set, a package's .msg comes from its prefix in the index."""
    from rotor_bearing_sim.recording.schema import find_interface_file
    fallback = find_interface_file('sensor_msgs/msg/PointCloud2')
    index = tmp_path / 'share' / 'ament_index' / 'resource_index' / 'packages'
    index.mkdir(parents=True)
    (index / 'sensor_msgs').write_text('')
    msg_dir = tmp_path / 'share' / 'sensor_msgs' / 'msg'
    msg_dir.mkdir(parents=True)
    (msg_dir / 'PointCloud2.msg').write_text(open(fallback).read())
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path))
    assert find_interface_file('sensor_msgs/msg/PointCloud2') == str(msg_dir / 'PointCloud2.msg')
    # a package the index does not know: the <sys.prefix>/share fallback
    assert find_interface_file('std_msgs/msg/Header').startswith(sys.prefix)


def test_chunk_size_cap_and_count(tmp_path):
    """A burst closes chunks at the size cap; the writer's count is the file's."""
    from rclpy.serialization import serialize_message
    from rotor_bearing_sim.recording.writer import Ros2McapWriter
    path = tmp_path / 'cap.mcap'
    writer = Ros2McapWriter(str(path), max_chunk_bytes=50_000, fsync=False)
    writer.create()
    channel = writer.add_channel('/v', 'sensor_msgs/msg/PointCloud2')
    for k in range(20):
        msg, stamp_ns, _ = block_message(VIBRATION_FIELDS, VIBRATION_RATE_HZ, k)
        writer.add_message(channel, serialize_message(msg), stamp_ns)
    writer.finish()
    with open(path, 'rb') as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    # 11.4 kB payloads: a chunk is closed once past 50 kB, after every 5th block
    assert len(chunks) == writer.chunk_count == 4
    assert max(c.uncompressed_size for c in chunks) < 50_000 + 12_000
    assert open_recording(path).message_count('/v') == 20
