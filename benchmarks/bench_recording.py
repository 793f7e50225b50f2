"""
Benchmark the recording: CPU share of one core at default rates, MB/s, reader speed.

1. Recording cost: 60 s of realistic traffic at the node's default rates (vibration 20 kHz in
   10 ms blocks of t, x, y, vx, vy, ax, ay; contact forces 10 kHz in 10 ms blocks of t,
   cage_angle, q_1..q_Nb; joint_states at 100 Hz; diagnostics at 1 Hz), computed by the core
   simulator, fed to a Recorder as fast as possible. CPU share = process CPU time (all threads:
   serialization in the caller, append, zstd and fsync in the writer thread) / 60 s.
   The caller-side cost per 10 ms tick (record() of that tick's messages) is reported too.
2. MB/s written: file bytes per second of recorded (real) time.
3. Reader: a synthetic 10-minute file at default rates (the 60 s of payloads repeated with
   new stamps, 1 s chunks); load time of open_recording + vibration() + contact_forces().
   A sample is one value of one signal at one instant (t excluded): a vibration row carries 6,
   a force row 1 + Nb.

Targets: recording <= 10 % of one core; reader >= 20 million samples/s. The reader runs in
fresh processes (cold memory: on this VM first-touch page faults of the ~1.2 GB of columns
are a large share of the load time); best and median of READ_REPEATS runs are reported, with
the machine's load average, since other jobs share the 2 cores.
Run: .venv/bin/python benchmarks/bench_recording.py [--quick]
"""

import argparse
import json
import os
import struct
import subprocess
import sys
import tempfile
import time

import numpy as np

from rotor_bearing_sim import __version__
from rotor_bearing_sim.core import BearingParams, BearingSimulator, geometry

RECORD_S = 60
READ_REPEATS = 3  # the reader runs in fresh processes; best and median reported
PACED_S = 5  # real-time paced run: per-tick latency of record(), with and without thread
READ_S = 600
TICK_S = 0.01
VIB_FIELDS = ('t', 'x', 'y', 'vx', 'vy', 'ax', 'ay')
RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'results',
                       'bench_recording.json')


def _encode(names, table, stamp_ns):
    from sensor_msgs.msg import PointCloud2, PointField
    msg = PointCloud2()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.header.frame_id = 'bearing'
    msg.height, msg.width = 1, table.shape[0]
    msg.fields = [PointField(name=n, offset=8 * i, datatype=PointField.FLOAT64, count=1)
                  for i, n in enumerate(names)]
    msg.point_step = 8 * len(names)
    msg.row_step = msg.point_step * table.shape[0]
    msg.data = np.ascontiguousarray(table, '<f8').tobytes()
    msg.is_dense = True
    return msg


def realistic_traffic(seconds: int):
    """Return the messages of `seconds` of default-rate traffic, per tick, from the core."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from sensor_msgs.msg import JointState
    params = BearingParams()
    nb = params.n_rollers
    force_fields = ('t', 'cage_angle') + tuple('q_%d' % j for j in range(1, nb + 1))
    sim = BearingSimulator(params)
    ticks = []
    steps_per_tick = int(round(TICK_S / params.dt_s))
    for k in range(int(round(seconds / TICK_S))):
        out = sim.advance(n_steps=steps_per_tick, speed_rpm=1500.0, load_n=6.0, decimate=5)
        stamp_ns = int(round(k * TICK_S * 1e9))
        vib = np.column_stack((np.arange(200) * 5e-5, out.x, out.y, out.vx, out.vy, out.ax,
                               out.ay))
        forces = np.column_stack((np.arange(100) * 1e-4, out.theta_cage[1::2],
                                  out.q_in[1::2]))
        msgs = [('/vibration', _encode(VIB_FIELDS, vib, stamp_ns)),
                ('/contact_forces', _encode(force_fields, forces, stamp_ns))]
        position = [float(out.theta_shaft[-1]), float(out.theta_cage[-1])]
        joints = JointState(name=['shaft', 'cage'], position=position,
                            velocity=[geometry.rpm_to_rad_s(1500.0), 60.0])
        joints.header.stamp.sec, joints.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msgs.append(('/joint_states', joints))
        if k % 100 == 0:
            status = DiagnosticStatus(name='bearing', message='ok', values=[
                KeyValue(key='key_%02d' % i, value='%.6f' % (i * 1.5)) for i in range(30)])
            msgs.append(('/diagnostics', DiagnosticArray(status=[status])))
        ticks.append((stamp_ns + steps_per_tick * 10_000, msgs))
    return ticks, nb


def bench_record(ticks, directory: str) -> dict:
    """Feed the traffic to a Recorder as fast as possible; CPU, caller cost, bytes."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile
    from rotor_bearing_sim.recording.recorder import Recorder
    from sensor_msgs.msg import JointState, PointCloud2
    topics = {'/vibration': (PointCloud2, QoSProfile(depth=100)),
              '/contact_forces': (PointCloud2, QoSProfile(depth=100)),
              '/joint_states': (JointState, QoSProfile(depth=10)),
              '/diagnostics': (DiagnosticArray, QoSProfile(depth=10))}
    path = os.path.join(directory, 'record.mcap')
    recorder = Recorder(path, topics, BearingParams().to_dict, __version__)
    seconds = len(ticks) * TICK_S
    cpu0, wall0 = time.process_time(), time.perf_counter()
    recorder.start()
    caller = []
    for t_ns, msgs in ticks:
        c0 = time.thread_time()
        for topic, msg in msgs:
            recorder.record(topic, msg, t_ns)
        caller.append(time.thread_time() - c0)
    caller_cpu = sum(caller)
    recorder.stop()
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    size = os.path.getsize(path)
    raw = sum(len(b) for b in _payload_sizes(ticks))
    assert recorder.error is None, recorder.error
    return {'recorded_s': seconds, 'messages': recorder.messages_written,
            'cpu_s': cpu, 'wall_s': wall, 'cpu_share_of_one_core': cpu / seconds,
            'caller_cpu_share_of_one_core': caller_cpu / seconds,
            'caller_ms_per_tick_p99': float(np.percentile(caller, 99) * 1e3),
            'caller_ms_per_tick_max': float(np.max(caller) * 1e3),
            'file_bytes': size, 'payload_bytes': raw, 'compression_ratio': size / raw,
            'mb_per_s_written': size / seconds / 1e6, 'path': path}


def bench_paced(ticks, directory: str, background: bool) -> dict:
    """Record at the node's pace (one tick per 10 ms); wall time of each tick's record()."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile
    from rotor_bearing_sim.recording.recorder import Recorder
    from sensor_msgs.msg import JointState, PointCloud2
    topics = {'/vibration': (PointCloud2, QoSProfile(depth=100)),
              '/contact_forces': (PointCloud2, QoSProfile(depth=100)),
              '/joint_states': (JointState, QoSProfile(depth=10)),
              '/diagnostics': (DiagnosticArray, QoSProfile(depth=10))}
    path = os.path.join(directory, 'paced_%s.mcap' % background)
    recorder = Recorder(path, topics, BearingParams().to_dict, __version__,
                        background=background)
    recorder.start()
    latency = []
    next_tick = time.perf_counter()
    for t_ns, msgs in ticks:
        start = time.perf_counter()
        for topic, msg in msgs:
            recorder.record(topic, msg, t_ns)
        latency.append(time.perf_counter() - start)
        next_tick += TICK_S
        time.sleep(max(0.0, next_tick - time.perf_counter()))
    recorder.stop()
    latency_ms = np.array(latency) * 1e3
    return {'background_thread': background, 'ticks': len(ticks),
            'tick_ms_p50': float(np.median(latency_ms)),
            'tick_ms_p99': float(np.percentile(latency_ms, 99)),
            'tick_ms_max': float(np.max(latency_ms)),
            'chunks': recorder.chunks_written}


def _payload_sizes(ticks):
    from rclpy.serialization import serialize_message
    return [serialize_message(m) for _, msgs in ticks[:100] for _, m in msgs] * (
        len(ticks) // 100)


def write_long_file(ticks, path: str, seconds: int) -> int:
    """Write `seconds` of traffic: the ticks' payloads repeated with shifted stamps."""
    from rclpy.serialization import serialize_message
    from rotor_bearing_sim.recording.recorder import qos_yaml
    from rotor_bearing_sim.recording.writer import Ros2McapWriter, run_metadata_record
    types = {'/vibration': 'sensor_msgs/msg/PointCloud2',
             '/contact_forces': 'sensor_msgs/msg/PointCloud2',
             '/joint_states': 'sensor_msgs/msg/JointState',
             '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}
    writer = Ros2McapWriter(path, fsync=False)
    writer.create()
    channels = {t: writer.add_channel(t, types[t], qos_yaml(None)) for t in types}
    payloads = [(t_ns, [(topic, bytearray(serialize_message(m)), topic != '/diagnostics')
                        for topic, m in msgs]) for t_ns, msgs in ticks]
    period_ns = int(round(len(ticks) * TICK_S * 1e9))
    stamp = struct.Struct('<iI')
    for rep in range(int(round(seconds / (len(ticks) * TICK_S)))):
        for i, (t_ns, msgs) in enumerate(payloads):
            shift = rep * period_ns
            for topic, data, stamped in msgs:
                if stamped:
                    sec, nsec = stamp.unpack_from(data, 4)
                    sec, nsec = divmod(sec * 1_000_000_000 + nsec + shift, 1_000_000_000)
                    stamp.pack_into(data, 4, sec, nsec)
                writer.add_message(channels[topic], bytes(data), t_ns + shift)
                if stamped:  # restore for the next repetition
                    sec, nsec = divmod(sec * 1_000_000_000 + nsec - shift, 1_000_000_000)
                    stamp.pack_into(data, 4, sec, nsec)
            if i % 100 == 99:
                writer.close_chunk()
    writer.finish(run_metadata_record(BearingParams().to_dict(), __version__, [], True))
    return os.path.getsize(path)


READ_SCRIPT = r"""
import json, sys, time
import numpy as np
from rotor_bearing_sim.recording.reader import open_recording
t0 = time.perf_counter()
rec = open_recording(sys.argv[1])
t1 = time.perf_counter()
vib = rec.vibration()
forces = rec.contact_forces()
t2 = time.perf_counter()
assert forces['q'].shape == (len(forces['t']), int(sys.argv[2]))
assert np.all(np.diff(vib['t']) > 0)
print(json.dumps({'load_s': t2 - t0, 'scan_s': t1 - t0, 'columns_s': t2 - t1,
                  'vibration_rows': len(vib['t']), 'force_rows': len(forces['t']),
                  'recorded_s': float(vib['t'][-1] - vib['t'][0])}))
"""


def bench_read(path: str, nb: int, repeats: int) -> dict:
    """Load a long file in fresh processes (cold memory): time, rows, samples per second."""
    runs = []
    for _ in range(repeats):
        out = subprocess.run([sys.executable, '-c', READ_SCRIPT, path, str(nb)],
                             capture_output=True, text=True, check=True)
        runs.append(json.loads(out.stdout))
    loads = sorted(r['load_s'] for r in runs)
    best = min(runs, key=lambda r: r['load_s'])
    samples = best['vibration_rows'] * 6 + best['force_rows'] * (1 + nb)
    return dict(best, file_bytes=os.path.getsize(path), repeats=repeats,
                load_s_all=[r['load_s'] for r in runs], load_s_median=loads[len(loads) // 2],
                samples=samples, samples_per_s=samples / best['load_s'],
                samples_per_s_median=samples / loads[len(loads) // 2],
                rows_per_s=(best['vibration_rows'] + best['force_rows']) / best['load_s'])


def main(argv=None) -> int:
    """Run the benchmark, print a table and write the JSON results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--quick', action='store_true', help='10 s record, 60 s read file')
    args = parser.parse_args(argv)
    record_s, read_s = (10, 60) if args.quick else (RECORD_S, READ_S)
    t0 = time.perf_counter()
    ticks, nb = realistic_traffic(record_s)
    gen_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as directory:
        rec = bench_record(ticks, directory)
        paced_ticks = ticks[:int(round(PACED_S / TICK_S))]
        paced = [bench_paced(paced_ticks, directory, background)
                 for background in (True, False)]
        long_path = os.path.join(directory, 'long.mcap')
        t0 = time.perf_counter()
        write_long_file(ticks, long_path, read_s)
        write_s = time.perf_counter() - t0
        read = bench_read(long_path, nb, READ_REPEATS)
    rec.pop('path')
    results = {
        'version': __version__, 'python': sys.version.split()[0], 'cpus': os.cpu_count(),
        'load_average_1_5_15_min_at_end': list(os.getloadavg()),
        'traffic_generation_s': gen_s, 'record': rec, 'paced': paced,
        'long_file_write_s': write_s, 'read': read,
        'targets': {'record_cpu_share_max': 0.10, 'reader_samples_per_s_min': 20e6},
        'targets_met': {'record': rec['cpu_share_of_one_core'] <= 0.10,
                        'read_median': read['samples_per_s_median'] >= 20e6},
    }
    rows = [
        ('recorded traffic', '%d s at default rates, %d messages' % (
            rec['recorded_s'], rec['messages'])),
        ('recording CPU, all threads', '%.2f %% of one core (target <= 10 %%)'
         % (100 * rec['cpu_share_of_one_core'])),
        ('  of which caller (record())', '%.2f %% of one core; CPU per tick p99 %.3f ms, '
         'max %.3f ms' % (100 * rec['caller_cpu_share_of_one_core'],
                          rec['caller_ms_per_tick_p99'], rec['caller_ms_per_tick_max'])),
    ] + [
        ('paced %.0f s, %s' % (
            PACED_S, 'writer thread' if p['background_thread'] else 'inline (no thread)'),
         'record() per 10 ms tick: p50 %.3f ms, p99 %.3f ms, max %.3f ms'
         % (p['tick_ms_p50'], p['tick_ms_p99'], p['tick_ms_max'])) for p in paced
    ] + [
        ('written', '%.3f MB/s of recorded time (zstd ratio %.3f)'
         % (rec['mb_per_s_written'], rec['compression_ratio'])),
        ('reader file', '%.0f s, %.1f MB' % (read['recorded_s'], read['file_bytes'] / 1e6)),
        ('reader load (fresh process)', 'best of %d %.2f s (scan %.2f s, columns %.2f s), '
         'median %.2f s' % (read['repeats'], read['load_s'], read['scan_s'], read['columns_s'],
                            read['load_s_median'])),
        ('reader speed', 'best %.1f M samples/s, median %.1f (target >= 20); %.1f M rows/s'
         % (read['samples_per_s'] / 1e6, read['samples_per_s_median'] / 1e6,
            read['rows_per_s'] / 1e6)),
        ('machine load average', '%.2f %.2f %.2f (1, 5, 15 min; %d CPUs)'
         % (os.getloadavg() + (os.cpu_count(),))),
    ]
    width = max(len(r[0]) for r in rows)
    print('bench_recording (%d CPUs)' % os.cpu_count())
    for name, value in rows:
        print('  %-*s  %s' % (width, name, value))
    os.makedirs(os.path.dirname(RESULTS), exist_ok=True)
    with open(RESULTS, 'w') as stream:
        json.dump(results, stream, indent=2)
    print(json.dumps(results['targets_met']))
    print('results: %s' % RESULTS)
    return 0


if __name__ == '__main__':
    sys.exit(main())
