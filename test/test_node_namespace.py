"""Two namespaced bearing nodes side by side: each its own topics, commands and status."""

from diagnostic_msgs.msg import DiagnosticArray
from node_harness import diagnostics_values, NodeProcess, Probe, STARTUP_TIMEOUT_S
import pytest
from rotor_bearing_sim.core import geometry
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64

DOMAIN_ID = 74
SPEEDS = {'rig1': 1000.0, 'rig2': 1500.0}
pytestmark = pytest.mark.ros


def test_two_rigs_without_crosstalk():
    """/rig1 and /rig2 stream their own speeds; a command to rig1 leaves rig2 alone."""
    probe = Probe(DOMAIN_ID)
    joints = {ns: probe.collect(JointState, f'/{ns}/joint_states') for ns in SPEEDS}
    blocks = {ns: probe.collect(PointCloud2, f'/{ns}/vibration') for ns in SPEEDS}
    diags = probe.collect(DiagnosticArray, '/diagnostics')
    cmd = probe.node.create_publisher(Float64, '/rig1/speed_cmd', 10)
    nodes = [NodeProcess(DOMAIN_ID, ['-r', f'__ns:=/{ns}', '-p', f'speed_rpm:={rpm}',
                                     '-p', f'publish_clock:={ns == "rig1"}',
                                     '-p', 'max_acceleration_rpm_per_s:=10000.0'])
             for ns, rpm in SPEEDS.items()]
    try:
        assert probe.wait_for(lambda: all(blocks.values()) and all(joints.values()),
                              STARTUP_TIMEOUT_S), [n.output() for n in nodes]
        for ns, rpm in SPEEDS.items():
            assert all(m.velocity[0] == pytest.approx(geometry.rpm_to_rad_s(rpm))
                       for m in joints[ns])
        assert probe.wait_for(lambda: cmd.get_subscription_count() == 1, 10.0)
        cmd.publish(Float64(data=1200.0))
        target = geometry.rpm_to_rad_s(1200.0)
        assert probe.wait_for(lambda: joints['rig1'][-1].velocity[0] == pytest.approx(target),
                              10.0)
        n_rig2 = len(joints['rig2'])
        assert probe.wait_for(lambda: len(joints['rig2']) > n_rig2 + 20, 5.0)
        assert all(m.velocity[0] == pytest.approx(geometry.rpm_to_rad_s(SPEEDS['rig2']))
                   for m in joints['rig2'])

        def latest():
            return {m.status[0].name: diagnostics_values(m) for m in diags}

        # Each node reports under its own name; rig1's status follows its command.
        assert probe.wait_for(lambda: float(latest().get('/rig1/bearing', {}).get(
            'speed_target_rpm', 0.0)) == 1200.0, 5.0)
        assert probe.wait_for(lambda: '/rig2/bearing' in latest(), 5.0)
        assert float(latest()['/rig2/bearing']['speed_target_rpm']) == SPEEDS['rig2']
    finally:
        codes = [n.stop() for n in nodes]
        for n in nodes:
            n.__exit__()
        probe.close()
    assert codes == [0, 0]
