"""Speed and load commands, parameters and reset of a real bearing_node process."""

import math

from diagnostic_msgs.msg import DiagnosticArray
from node_harness import (block_sample_times_ns, diagnostics_values, NodeProcess, Probe,
                          STARTUP_TIMEOUT_S)
import numpy as np
import pytest
from rotor_bearing_sim.core import BearingParams, geometry
from rotor_bearing_sim.node.blocks import decode_block, ns_from_stamp
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

DOMAIN_ID = 72
START_RPM = 1000.0
NEW_RPM = 1500.0
ACCELERATION = 2000.0           # rev/min/s: 1000 -> 1500 in 0.25 s
WINDOW_S = 1.0                  # spectrum window: 1 Hz bins
SETTLE_S = 0.3                  # after the speed is reached (damping time ~ 4 ms)
VIB_PERIOD_NS = 50_000
pytestmark = pytest.mark.ros


@pytest.fixture(scope='module')
def rig():
    """Run a node at START_RPM; yield the probe, the process and the collected messages."""
    probe = Probe(DOMAIN_ID)
    rig = {'probe': probe,
           'vib': probe.collect(PointCloud2, 'vibration'),
           'joints': probe.collect(JointState, 'joint_states'),
           'diags': probe.collect(DiagnosticArray, '/diagnostics'),
           'speed': probe.node.create_publisher(Float64, 'speed_cmd', 10),
           'load': probe.node.create_publisher(Float64, 'load_cmd', 10),
           'params': BearingParams.from_yaml('config/harsha2005.yaml')}
    with NodeProcess(DOMAIN_ID, ['-p', f'speed_rpm:={START_RPM}',
                                 '-p', f'max_acceleration_rpm_per_s:={ACCELERATION}',
                                 '-p', 'diagnostics_period_s:=0.2']) as node:
        rig['node'] = node
        assert probe.wait_for(lambda: len(rig['vib']) > 0, STARTUP_TIMEOUT_S), node.output()
        assert probe.wait_for(lambda: rig['speed'].get_subscription_count() > 0
                              and rig['load'].get_subscription_count() > 0, 10.0)
        yield rig
    probe.close()


def _latest_diag(rig) -> dict:
    return diagnostics_values(rig['diags'][-1]) if rig['diags'] else {}


def _wait_diag(rig, condition, timeout=10.0) -> dict:
    """Wait until the newest diagnostics satisfy `condition`; return them."""
    ok = rig['probe'].wait_for(lambda: rig['diags'] and condition(_latest_diag(rig)), timeout)
    assert ok, (str(_latest_diag(rig)), rig['node'].output()[-3000:])
    return _latest_diag(rig)


def _stream(blocks, field='y'):
    """Return (sample times ns, values) of a list of vibration blocks."""
    times = np.concatenate([block_sample_times_ns(b) for b in blocks])
    values = np.concatenate([decode_block(b)[field] for b in blocks])
    return times, values


def _assert_no_gap(blocks):
    times, _ = _stream(blocks)
    assert np.all(np.diff(times) == VIB_PERIOD_NS)


def _window(rig, start_ns):
    """Wait for WINDOW_S of vibration from sim time start_ns; return that y."""
    end_ns = start_ns + int(WINDOW_S * 1e9)
    assert rig['probe'].wait_for(
        lambda: rig['vib'] and ns_from_stamp(rig['vib'][-1].header.stamp) > end_ns, 10.0)
    times, y = _stream(rig['vib'])
    keep = (times >= start_ns) & (times < end_ns)
    assert keep.sum() == round(WINDOW_S * 1e9 / VIB_PERIOD_NS)
    return y[keep]


def _peak_hz(y) -> float:
    """Return the frequency (Hz) of the strongest line of y in 20 .. 500 Hz."""
    n = 8 * y.shape[0]                                   # zero padding: finer peak
    spectrum = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(y.shape[0]), n))
    f = np.fft.rfftfreq(n, VIB_PERIOD_NS * 1e-9)
    band = (f > 20.0) & (f < 500.0)
    return float(f[band][np.argmax(spectrum[band])])


def _speed_reached_ns(rig, rpm) -> int:
    target = geometry.rpm_to_rad_s(rpm)
    assert rig['probe'].wait_for(
        lambda: any(m.velocity[0] == pytest.approx(target) for m in rig['joints']), 10.0)
    return min(ns_from_stamp(m.header.stamp) for m in rig['joints']
               if m.velocity[0] == pytest.approx(target))


def test_speed_cmd_moves_the_vc_line(rig):
    """The spectrum's VC line moves from Nb f_cage at 1000 to Nb f_cage at 1500 rev/min."""
    p = rig['params']
    start = ns_from_stamp(rig['vib'][-1].header.stamp) + int(SETTLE_S * 1e9)
    before = _peak_hz(_window(rig, start))
    rig['speed'].publish(Float64(data=NEW_RPM))
    reached = _speed_reached_ns(rig, NEW_RPM)
    after = _peak_hz(_window(rig, reached + int(SETTLE_S * 1e9)))
    assert before == pytest.approx(geometry.vc_frequency_hz(START_RPM, p), abs=1.0)
    assert after == pytest.approx(geometry.vc_frequency_hz(NEW_RPM, p), abs=1.0)
    # The actual speed ramped at max_acceleration_rpm_per_s.
    ramp = [(ns_from_stamp(m.header.stamp) * 1e-9, m.velocity[0] * 60.0 / (2.0 * math.pi))
            for m in rig['joints'] if 1050.0 < m.velocity[0] * 60.0 / (2.0 * math.pi) < 1450.0]
    slope = np.polyfit(*zip(*ramp), 1)[0]
    assert slope == pytest.approx(ACCELERATION, rel=0.01)
    _assert_no_gap(rig['vib'])


def test_bad_commands_are_refused_and_the_stream_goes_on(rig):
    """NaN, infinities, negatives and values over the limits are refused and counted."""
    rig['load'].publish(Float64(data=20.0))
    _wait_diag(rig, lambda d: float(d['load_actual_n']) == 20.0)
    n_blocks = len(rig['vib'])
    bad_speeds = [math.nan, math.inf, -math.inf, -5.0, 12_001.0]
    bad_loads = [math.nan, -1.0, 501.0]
    for value in bad_speeds:
        rig['speed'].publish(Float64(data=value))
    for value in bad_loads:
        rig['load'].publish(Float64(data=value))
    d = _wait_diag(rig, lambda d: int(d['rejected_commands']) == 8)
    assert float(d['speed_target_rpm']) == NEW_RPM
    assert float(d['load_target_n']) == 20.0
    output = rig['node'].output()
    assert 'speed_cmd = -5.0 rev/min refused: must be >= 0' in output
    assert 'speed_cmd = 12001.0 rev/min refused: must be <= max_speed_rpm = 12000.0' in output
    assert 'speed_cmd = nan rev/min refused: must be finite' in output
    assert 'load_cmd = 501.0 N refused: must be <= max_load_n = 500.0' in output
    levels = [diagnostics_values(m) for m in rig['diags']]
    warned = [v for v in levels if v['_level'] == b'\x01' and 'refused' in v['_message']]
    assert warned, levels[-1]
    assert rig['probe'].wait_for(lambda: len(rig['vib']) > n_blocks + 20, 5.0)
    _assert_no_gap(rig['vib'])


def test_bad_parameter_values_are_refused_with_the_limit(rig):
    """Invalid parameter values are refused with a reason naming the value and limit."""
    cases = {
        'clearance_m': (1e-3, 'clearance_m = 0.001 is invalid: must be < 0.1 * roller_radius_m'),
        'output_rate_hz': (30_000, 'output_rate_hz = 30000 is invalid: must divide the model '
                                   'rate 1/dt_s = 100000'),
        'block_duration_s': (0.01234, 'block_duration_s = 0.01234 is invalid'),
        'max_speed_rpm': (1000.0, 'max_speed_rpm = 1000.0 is invalid: must be >= the current '
                                  'speed_cmd target 1500 rev/min'),
        'damping_n_s_per_m': (-1.0, 'out of range'),
        'n_rollers': (9, 'read-only'),
    }
    n_blocks = len(rig['vib'])
    for name, (value, reason) in cases.items():
        result = rig['probe'].set_parameters('/bearing', {name: value})
        assert result is not None and len(result) == 1
        assert not result[0].successful, name
        assert reason in result[0].reason, (name, result[0].reason)
    values = rig['probe'].get_parameters('/bearing', ['clearance_m', 'output_rate_hz',
                                                      'n_rollers'])
    assert values == [1e-6, 20_000, 8]
    result = rig['probe'].set_parameters('/bearing', {'clearance_m': 2e-6,
                                                      'unbalance_force_n': 0.5})
    assert all(r.successful for r in result), [r.reason for r in result]
    assert rig['probe'].get_parameters('/bearing', ['clearance_m']) == [2e-6]
    assert rig['probe'].wait_for(lambda: len(rig['vib']) > n_blocks + 20, 5.0)
    _assert_no_gap(rig['vib'])
    assert _latest_diag(rig)['_level'] != b'\x02'          # not ERROR: still stepping


def test_reset_restores_the_initial_state_without_a_gap(rig):
    """~/reset brings back the initial speed and load; sim time and the stream go on."""
    client = rig['probe'].node.create_client(Trigger, '/bearing/reset')
    sim_before = float(_latest_diag(rig)['sim_time_s'])
    response = rig['probe'].call(client, Trigger.Request())
    assert response is not None and response.success, response
    assert 'initial state restored' in response.message
    d = _wait_diag(rig, lambda d: float(d['speed_target_rpm']) == START_RPM)
    assert float(d['speed_actual_rpm']) == START_RPM
    assert float(d['load_actual_n']) == rig['params'].load_n
    assert float(d['sim_time_s']) > sim_before
    n_blocks = len(rig['vib'])
    assert rig['probe'].wait_for(lambda: len(rig['vib']) > n_blocks + 20, 5.0)
    _assert_no_gap(rig['vib'])


def _run_speed_ramp(rig, *args: str) -> None:
    """Run the speed_ramp script with `args` to its end; check it exited 0 and quietly."""
    ramp = NodeProcess(DOMAIN_ID, module='rotor_bearing_sim.node.speed_ramp', args=args)
    try:
        assert rig['probe'].wait_for(lambda: ramp.proc.poll() is not None, 20.0), ramp.output()
        assert ramp.proc.returncode == 0, ramp.output()
        assert 'not acknowledged' not in ramp.output()
    finally:
        ramp.stop()


def test_speed_ramp_script_drives_the_node(rig):
    """speed_ramp publishes its profile to speed_cmd; the node follows it to the end value."""
    _run_speed_ramp(rig, '--rate', '50', 'points', '0:1000', '0.4:1200')
    d = _wait_diag(rig, lambda d: float(d['speed_actual_rpm']) == 1200.0)
    assert float(d['speed_target_rpm']) == 1200.0


def test_speed_ramp_last_command_survives_the_exit(rig):
    """A one-point profile is published once and the script exits: the node still gets it."""
    for rpm in (1100.0, 1000.0):
        _run_speed_ramp(rig, 'points', f'0:{rpm}')
        d = _wait_diag(rig, lambda d: float(d['speed_actual_rpm']) == rpm)
        assert float(d['speed_target_rpm']) == rpm


def test_divergence_is_an_error_the_node_keeps_serving_and_reset_recovers(rig):
    """A diverging model: ERROR with the reason, stepping stops, parameters and reset work."""
    result = rig['probe'].set_parameters('/bearing', {'unbalance_force_n': 1e8})
    assert result[0].successful, result[0].reason
    d = _wait_diag(rig, lambda d: d['_level'] == b'\x02')
    assert 'model diverged' in d['_message'] and 'half a roller radius' in d['_message']
    n_diags = len(rig['diags'])
    stopped_at = float(d['sim_time_s'])
    d = _wait_diag(rig, lambda d: len(rig['diags']) >= n_diags + 3)
    assert d['_level'] == b'\x02' and float(d['sim_time_s']) == stopped_at
    result = rig['probe'].set_parameters('/bearing', {'unbalance_force_n': 0.0})
    assert result[0].successful, result[0].reason
    client = rig['probe'].node.create_client(Trigger, '/bearing/reset')
    response = rig['probe'].call(client, Trigger.Request())
    assert response is not None and response.success
    d = _wait_diag(rig, lambda d: float(d['sim_time_s']) > stopped_at + 0.5)
    assert d['_level'] != b'\x02'
    n_blocks = len(rig['vib'])
    assert rig['probe'].wait_for(lambda: len(rig['vib']) > n_blocks + 20, 5.0)
    stamps = np.array([ns_from_stamp(b.header.stamp) for b in rig['vib']])
    assert np.all(np.diff(stamps) > 0) and np.all(stamps % VIB_PERIOD_NS == 0)
    _assert_no_gap(rig['vib'][n_blocks:])            # the new stream is continuous again


def test_output_rate_change_starts_a_stream_at_the_new_rate(rig):
    """output_rate_hz 50 kHz at runtime: new blocks of 500 samples, 20 us apart, on grid."""
    n_blocks = len(rig['vib'])
    result = rig['probe'].set_parameters('/bearing', {'output_rate_hz': 50_000})
    assert result[0].successful, result[0].reason
    assert rig['probe'].wait_for(lambda: sum(b.width == 500 for b in rig['vib']) >= 10, 10.0)
    new = [b for b in rig['vib'][n_blocks:] if b.width == 500]
    times = np.concatenate([block_sample_times_ns(b) for b in new])
    assert np.all(np.diff(times) == 20_000)
    assert times[0] % 20_000 == 0
    old = [b for b in rig['vib'][n_blocks:] if b.width != 500]
    assert all(ns_from_stamp(b.header.stamp) < times[0] for b in old)
    assert sum(b.width < 200 for b in old) <= 1        # the old stream's short last block


def test_real_time_factor_changes_while_running(rig):
    """real_time_factor 0 runs flat out; back at 1 the node keeps pace without a backlog."""
    result = rig['probe'].set_parameters('/bearing', {'real_time_factor': 0.0})
    assert result[0].successful, result[0].reason
    d = _wait_diag(rig, lambda d: d['real_time_factor_target'] == '0'
                   and float(d['real_time_factor_achieved']) > 1.5)
    assert d['behind_s'] == 'n/a (flat out)'
    result = rig['probe'].set_parameters('/bearing', {'real_time_factor': 1.0})
    assert result[0].successful, result[0].reason
    n_diags = len(rig['diags'])
    d = _wait_diag(rig, lambda d: len(rig['diags']) >= n_diags + 3)
    assert d['real_time_factor_target'] == '1'
    assert float(d['behind_s']) < 0.05
    times = np.concatenate([block_sample_times_ns(b) for b in rig['vib'][-50:]])
    assert np.all(np.diff(times) == 20_000)          # the 50 kHz stream of the test before
