"""The node's streams, received from a real bearing_node process: timing, layout, content."""

from diagnostic_msgs.msg import DiagnosticArray
from node_harness import (block_sample_times_ns, diagnostics_values, NodeProcess, Probe,
                          STARTUP_TIMEOUT_S)
import numpy as np
import pytest
from rosgraph_msgs.msg import Clock
from rotor_bearing_sim.core import BearingParams, geometry
from rotor_bearing_sim.node.blocks import decode_block, force_fields, ns_from_stamp
from sensor_msgs.msg import JointState, PointCloud2

DOMAIN_ID = 71
SPEED_RPM = 1500.0
RECEIVE_S = 3.0
VIB_PERIOD_NS = 50_000        # 20 kHz, the default output_rate_hz
FORCE_PERIOD_NS = 100_000     # 10 kHz, the default force_rate_hz
BLOCK_S = 0.01
pytestmark = pytest.mark.ros


@pytest.fixture(scope='module')
def run():
    """Run the node with the default parameters; collect every stream for RECEIVE_S."""
    probe = Probe(DOMAIN_ID)
    vib = probe.collect(PointCloud2, 'vibration')
    vib_sensor_qos = probe.collect(PointCloud2, 'vibration', sensor_qos=True)
    forces = probe.collect(PointCloud2, 'contact_forces')
    joints = probe.collect(JointState, 'joint_states')
    clock = probe.collect(Clock, '/clock')
    diags = probe.collect(DiagnosticArray, '/diagnostics')
    with NodeProcess(DOMAIN_ID, ['-p', f'speed_rpm:={SPEED_RPM}']) as node:
        assert probe.wait_for(lambda: len(vib) > 0, STARTUP_TIMEOUT_S), node.output()
        first = len(vib)
        probe.spin_for(RECEIVE_S)
        assert len(vib) > first, node.output()
        yield {'vib': list(vib), 'forces': list(forces), 'joints': list(joints),
               'clock': list(clock), 'diags': list(diags), 'vib_sensor': list(vib_sensor_qos),
               'params': BearingParams.from_yaml('config/harsha2005.yaml')
               .replace(speed_rpm=SPEED_RPM), 'output': node.output()}
    probe.close()


def _sample_times(blocks):
    return np.concatenate([block_sample_times_ns(b) for b in blocks])


STREAMS = [('vib', VIB_PERIOD_NS), ('forces', FORCE_PERIOD_NS)]


@pytest.mark.parametrize('stream, period_ns', STREAMS)
def test_spacing_exact_across_blocks_without_gap(run, stream, period_ns):
    """Sample times step by exactly 1/rate within and across blocks: no gap, no overlap."""
    times = _sample_times(run[stream])
    assert np.all(np.diff(times) == period_ns)
    assert len(run[stream]) >= RECEIVE_S / BLOCK_S * 0.5


@pytest.mark.parametrize('stream, period_ns', STREAMS)
def test_stamps_on_the_sim_time_grid_and_monotonic(run, stream, period_ns):
    """header.stamp is the first sample's sim time, a multiple of the period, increasing."""
    stamps = np.array([ns_from_stamp(b.header.stamp) for b in run[stream]])
    assert np.all(np.diff(stamps) > 0)
    assert np.all(stamps % period_ns == 0)
    widths = np.array([b.width for b in run[stream]])
    assert np.all(widths == round(BLOCK_S * 1e9 / period_ns))
    assert all(b.header.frame_id == 'bearing' for b in run[stream])


def test_sample_count_matches_sim_time(run):
    """The samples received span exactly count x period, and keep up with the sim clock."""
    blocks = run['vib']
    first = ns_from_stamp(blocks[0].header.stamp)
    end = ns_from_stamp(blocks[-1].header.stamp) + blocks[-1].width * VIB_PERIOD_NS
    assert sum(b.width for b in blocks) * VIB_PERIOD_NS == end - first
    # The newest sim time (joint_states, /clock: same instants) is near the last block's
    # end: within one block plus the filter's look-ahead plus a few ticks (the last
    # messages of the two topics need not arrive in the order they were published).
    newest = max(ns_from_stamp(m.header.stamp) for m in run['joints'])
    assert abs(newest - end) < (BLOCK_S + 0.002 + 0.03) * 1e9
    clock = [ns_from_stamp(m.clock) for m in run['clock']]
    assert np.all(np.diff(clock) > 0)
    assert np.all(np.array(clock) % 10_000 == 0)        # whole model steps of 10 us


def test_vibration_fields_and_units(run):
    """Fields t, x, y, vx, vy, ax, ay: FLOAT64; v and a are the derivatives of x (SI)."""
    msg = run['vib'][-1]
    assert [f.name for f in msg.fields] == ['t', 'x', 'y', 'vx', 'vy', 'ax', 'ay']
    assert all(f.datatype == f.FLOAT64 and f.count == 1 for f in msg.fields)
    assert msg.height == 1 and msg.point_step == 56 and not msg.is_bigendian
    data = np.concatenate([decode_block(b) for b in run['vib']])
    assert np.array_equal(decode_block(msg)['t'], np.arange(msg.width) * 5e-5)
    dt = VIB_PERIOD_NS * 1e-9
    clearance = run['params'].clearance_m
    assert np.max(np.abs(data['y'])) < 10 * clearance          # metres, not mm or um
    # Compare d/dt of each column with the next one below 1 kHz (spectral derivative, then
    # the middle half, away from the segment's ends). Units off by 1e3 would fail.
    f = np.fft.rfftfreq(data.shape[0], dt)
    band = f < 1000.0
    middle = slice(data.shape[0] // 4, 3 * data.shape[0] // 4)
    for pos, vel in (('x', 'vx'), ('y', 'vy'), ('vx', 'ax'), ('vy', 'ay')):
        derivative = np.fft.irfft(np.fft.rfft(data[pos]) * 2j * np.pi * f * band,
                                  data.shape[0])[middle]
        low_vel = np.fft.irfft(np.fft.rfft(data[vel]) * band, data.shape[0])[middle]
        gain = np.dot(derivative, low_vel) / np.dot(low_vel, low_vel)
        residual = np.std(derivative - low_vel) / np.std(low_vel)
        assert gain == pytest.approx(1.0, abs=0.02) and residual < 0.05, (pos, vel, gain,
                                                                          residual)


def test_force_fields_and_static_balance(run):
    """Fields t, cage_angle, q_1..q_Nb; on average the forces carry the load and the weight."""
    p = run['params']
    msg = run['forces'][-1]
    assert tuple(f.name for f in msg.fields) == force_fields(p.n_rollers)
    data = np.concatenate([decode_block(b) for b in run['forces']])
    assert np.all((data['cage_angle'] >= 0.0) & (data['cage_angle'] < 2 * np.pi))
    q = np.column_stack([data[f'q_{j}'] for j in range(1, p.n_rollers + 1)])
    theta = data['cage_angle'][:, None] + 2 * np.pi * np.arange(p.n_rollers) / p.n_rollers
    support = np.mean(np.sum(-q * np.sin(theta), axis=1))      # upward force on the rotor, N
    weight = p.rotor_total_mass_kg * p.gravity_m_per_s2 + p.load_n
    assert support == pytest.approx(weight, rel=0.02)
    cage_step = np.diff(np.unwrap(data['cage_angle']))
    omega_cage = geometry.cage_speed_rad_s(geometry.rpm_to_rad_s(SPEED_RPM), p)
    assert np.allclose(cage_step, omega_cage * FORCE_PERIOD_NS * 1e-9, rtol=1e-6)


def test_joint_states(run):
    """joint_states names shaft and cage, with their speeds in rad/s."""
    msg = run['joints'][-1]
    p = run['params']
    shaft = geometry.rpm_to_rad_s(SPEED_RPM)
    assert list(msg.name) == ['shaft', 'cage']
    assert msg.velocity[0] == pytest.approx(shaft)
    assert msg.velocity[1] == pytest.approx(geometry.cage_speed_rad_s(shaft, p))
    stamps = [ns_from_stamp(m.header.stamp) for m in run['joints']]
    assert np.all(np.diff(stamps) > 0)


def test_diagnostics_report_the_run(run):
    """/diagnostics: OK or WARN, real-time factor near 1, speeds, Newton counts, contacts."""
    assert run['diags'], run['output']
    values = diagnostics_values(run['diags'][-1])
    assert values['_name'] == '/bearing'
    assert values['_level'] in (b'\x00', b'\x01')
    assert float(values['real_time_factor_target']) == 1.0
    assert 0.5 < float(values['real_time_factor_achieved']) < 1.5
    assert float(values['speed_actual_rpm']) == SPEED_RPM
    assert 1.0 <= float(values['newton_iterations_mean']) <= int(values['newton_iterations_max'])
    assert int(values['nonconverged_steps']) == 0
    assert 0 < int(values['contacts']) <= run['params'].n_rollers
    assert int(values['rejected_commands']) == 0


def test_sensor_data_subscriber_connects(run):
    """A best-effort subscriber (qos_profile_sensor_data) receives the blocks too."""
    assert len(run['vib_sensor']) > 0
    stamps = {ns_from_stamp(b.header.stamp) for b in run['vib']}
    assert {ns_from_stamp(b.header.stamp) for b in run['vib_sensor']} & stamps
