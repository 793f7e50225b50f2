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
Helpers of the recording tests (no tests here): blocks, wait_for, a small publisher node.

Run as a script it is the stand-in publisher node: vibration blocks (20 kHz samples, 200 per
block) and contact-force blocks (10 kHz, 100 per block) every 10 ms of sim time, recorded
through NodeRecording, speed commands from /speed_cmd recorded when they take effect.
"""

import os
import signal
import subprocess
import sys
import time

import numpy as np

VIBRATION_FIELDS = ('t', 'x', 'y', 'vx', 'vy', 'ax', 'ay')
N_ROLLERS = 4
FORCE_FIELDS = ('t', 'cage_angle') + tuple('q_%d' % j for j in range(1, N_ROLLERS + 1))
VIBRATION_RATE_HZ = 20000.0
FORCE_RATE_HZ = 10000.0
BLOCK_S = 0.01
PYTHON = sys.executable
HERE = os.path.abspath(__file__)


def wait_for(condition, timeout: float, interval: float = 0.02) -> bool:
    """Poll condition() until it is true or timeout (s) passes; return its last value."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value or time.monotonic() > deadline:
            return value
        time.sleep(interval)


def readable_message_count(path, topic: str) -> int:
    """Return how many `topic` messages a (possibly unfinished) file holds; 0 if unreadable."""
    from rotor_bearing_sim.recording.reader import open_recording, RecordingReadError
    try:
        return open_recording(path, warn=False).message_count(topic)
    except (RecordingReadError, KeyError):
        return 0


def block_message(fields, rate_hz: float, index: int, rng=None):
    """Return (PointCloud2, stamp_ns, table) of block `index` in our layout."""
    from sensor_msgs.msg import PointCloud2, PointField
    n = int(round(rate_hz * BLOCK_S))
    stamp_ns = int(round(index * BLOCK_S * 1e9))
    rng = rng if rng is not None else np.random.default_rng(index)
    table = rng.standard_normal((n, len(fields)))
    table[:, 0] = np.arange(n) / rate_hz
    msg = PointCloud2()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = 'bearing'
    msg.height, msg.width = 1, n
    msg.fields = [PointField(name=f, offset=8 * i, datatype=PointField.FLOAT64, count=1)
                  for i, f in enumerate(fields)]
    msg.is_bigendian = False
    msg.point_step = 8 * len(fields)
    msg.row_step = msg.point_step * n
    msg.data = table.astype('<f8').tobytes()
    msg.is_dense = True
    return msg, stamp_ns, table


def decode_block(msg) -> np.ndarray:
    """Return an (n, C) float64 array from one of our PointCloud2 blocks."""
    return np.frombuffer(bytes(msg.data), dtype='<f8').reshape(msg.width, len(msg.fields))


def ros_env(domain_id: int) -> dict:
    """Return an environment for a ROS subprocess on its own domain."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def start_fake_node(domain_id: int, *ros_args: str, blocks: int = 0, log_path=None, cwd=None):
    """Start the stand-in publisher node; returns the Popen (stdout+stderr to log_path)."""
    out = open(log_path, 'w') if log_path else subprocess.DEVNULL
    cmd = [PYTHON, HERE, str(blocks), '--ros-args'] + list(ros_args)
    return subprocess.Popen(cmd, env=ros_env(domain_id), stdout=out, stderr=subprocess.STDOUT,
                            cwd=cwd)


def stop_process(proc, sig=signal.SIGINT, timeout: float = 10.0) -> int:
    """Send a signal and wait for the exit code (kill after timeout)."""
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise


def fake_node_main(argv) -> int:
    """Publish blocks on a 10 ms timer, recording through NodeRecording."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.utilities import remove_ros_args
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import Float64, String

    from rotor_bearing_sim.recording.node_recording import NodeRecording

    own = remove_ros_args(argv)
    max_blocks = int(own[1]) if len(own) > 1 else 0
    rclpy.init(args=argv)
    node = rclpy.create_node('fake_bearing')
    vib_qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    force_qos = QoSProfile(depth=20, reliability=ReliabilityPolicy.BEST_EFFORT)
    vib_pub = node.create_publisher(PointCloud2, 'vibration', vib_qos)
    force_pub = node.create_publisher(PointCloud2, 'contact_forces', force_qos)
    status_pub = node.create_publisher(String, 'recording_status', 10)
    state = {'k': 0, 'speed': 1500.0}
    recording = NodeRecording(
        node, {'vibration': (PointCloud2, vib_qos), 'contact_forces': (PointCloud2, force_qos)},
        lambda: {'speed_rpm': state['speed'], 'n_rollers': N_ROLLERS, 'dt_s': 1e-5}, '0.1.0')

    def on_speed(msg):
        state['speed'] = msg.data
        recording.on_command('speed_cmd', msg, int(round(state['k'] * BLOCK_S * 1e9)))

    node.create_subscription(Float64, 'speed_cmd', on_speed, 10)

    def tick():
        if max_blocks and state['k'] >= max_blocks:
            return
        k = state['k']
        vib, stamp_ns, _ = block_message(VIBRATION_FIELDS, VIBRATION_RATE_HZ, k)
        forces, _, _ = block_message(FORCE_FIELDS, FORCE_RATE_HZ, k,
                                     rng=np.random.default_rng(10_000_000 + k))
        end_ns = stamp_ns + int(BLOCK_S * 1e9)
        # record, then publish, as bearing_node does: a SIGINT landing between the two
        # may then leave a block recorded but not sent, never sent but not recorded
        recording.on_publish('vibration', vib, end_ns)
        vib_pub.publish(vib)
        recording.on_publish('contact_forces', forces, end_ns)
        force_pub.publish(forces)
        state['k'] += 1
        status_pub.publish(String(data=repr(recording.status())))

    node.create_timer(BLOCK_S, tick)

    def on_term(signum, frame):
        raise ExternalShutdownException()

    signal.signal(signal.SIGTERM, on_term)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        recording.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(fake_node_main(sys.argv))


class Listener:
    """An in-process subscriber on its own domain; spins in a thread, keeps what arrives."""

    def __init__(self, domain_id: int, topics: dict, raw: bool = False):
        """Subscribe topics {name: (msg_type, qos)}; `raw` keeps serialized bytes."""
        import threading

        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('recording_test_listener', context=self.context)
        self.received = {name: [] for name in topics}
        self._lock = threading.Lock()
        for name, (msg_type, qos) in topics.items():
            self.node.create_subscription(
                msg_type, name, lambda msg, name=name: self._keep(name, msg), qos, raw=raw)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _keep(self, name, msg):
        with self._lock:
            self.received[name].append((time.monotonic(), msg))

    def _spin(self):
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except Exception:  # shutdown while spinning
            pass

    def count(self, name: str) -> int:
        """Return the number of messages received on a topic."""
        with self._lock:
            return len(self.received[name])

    def messages(self, name: str) -> list:
        """Return the messages received on a topic (arrival order)."""
        with self._lock:
            return [m for _, m in self.received[name]]

    def arrivals(self, name: str) -> list:
        """Return the monotonic arrival times of a topic's messages."""
        with self._lock:
            return [t for t, _ in self.received[name]]

    def call(self, srv_type, name: str, timeout: float = 10.0):
        """Call a service; return the response (None on timeout)."""
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                return None
            future = client.call_async(srv_type.Request())
            wait_for(future.done, timeout)
            return future.result() if future.done() else None
        finally:
            self.node.destroy_client(client)

    def close(self):
        """Stop spinning and shut the context down."""
        import rclpy
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=2.0)
