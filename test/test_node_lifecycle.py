"""Start-up and shutdown of bearing_node: SIGINT and SIGTERM, flat out, bad start values."""

import signal
import subprocess

from node_harness import NodeProcess, Probe, STARTUP_TIMEOUT_S
import pytest
from sensor_msgs.msg import PointCloud2

DOMAIN_ID = 73
EXIT_TIMEOUT_S = 1.0            # the issue: the node ends within a second
pytestmark = pytest.mark.ros


@pytest.fixture(scope='module')
def probe():
    """Give the tests a probe node on this module's domain."""
    probe = Probe(DOMAIN_ID)
    yield probe
    probe.close()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize('real_time_factor', [1.0, 0.0])
def test_signal_ends_the_node_cleanly(probe, sig, real_time_factor):
    """SIGINT or SIGTERM while streaming: exit code 0 within a second, in both modes."""
    blocks = probe.collect(PointCloud2, 'vibration')
    with NodeProcess(DOMAIN_ID, ['-p', f'real_time_factor:={real_time_factor}']) as node:
        assert probe.wait_for(lambda: len(blocks) >= 5, STARTUP_TIMEOUT_S), node.output()
        node.proc.send_signal(sig)
        try:
            code = node.proc.wait(EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f'still running {EXIT_TIMEOUT_S} s after {sig.name}')
        assert code == 0, node.output()
        assert 'Traceback' not in node.output()


@pytest.mark.parametrize('ros_args, message', [
    (['-p', 'clearance_m:=0.001'], 'clearance_m = 0.001 is invalid: must be < 0.1 * '
                                   'roller_radius_m = 0.0005'),
    (['-p', 'output_rate_hz:=30000'], 'output_rate_hz = 30000 is invalid: must divide'),
    (['-p', 'speed_rpm:=20000.0'], 'speed_rpm = 20000.0 is invalid: must be <= '
                                   'max_speed_rpm = 12000.0'),
])
def test_bad_start_value_is_a_one_line_error(ros_args, message):
    """A bad value at start-up ends the node with code 1 and one line naming value and limit."""
    with NodeProcess(DOMAIN_ID, ros_args) as node:
        code = node.proc.wait(STARTUP_TIMEOUT_S)
        lines = [line for line in node.output().splitlines() if line.strip()]
    assert code == 1
    assert lines[-1] == f'bearing_node: {message}' or message in lines[-1], lines
    assert 'Traceback' not in '\n'.join(lines)
