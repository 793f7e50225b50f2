"""bearing_sim simulate / plot: the .npz layout, the figure, and one-line errors."""

import json

import numpy as np
import pytest

from rotor_bearing_sim.cli import main
from rotor_bearing_sim.offline import cli as offline_cli

META_KEYS = {'n_rollers', 'pitch_radius_m', 'roller_radius_m', 'clearance_m', 'load_n',
             'speed_rpm', 'dt_s', 'model'}


@pytest.mark.parametrize('model', ['full', 'reduced'])
def test_simulate_writes_npz_and_plot_draws_it(tmp_path, model):
    """Simulate writes the documented arrays and meta; plot writes a PNG."""
    run = tmp_path / 'run.npz'
    rc = main(['simulate', '--config', 'config/harsha2005.yaml', '--speed-rpm', '1500',
               '--duration', '0.2', '--output', str(run), '--model', model, '--load', '8'])
    assert rc == 0
    with np.load(run) as data:
        n = data['t'].shape[0]
        assert n == 20000
        for name in ('x', 'y', 'vx', 'vy', 'ax', 'ay', 'theta_cage'):
            assert data[name].shape == (n,)
        for name in ('rho', 'q_in', 'q_out'):
            assert data[name].shape == (n, 8)
        meta = json.loads(str(data['meta']))
    assert META_KEYS <= set(meta)
    assert (meta['model'], meta['speed_rpm'], meta['load_n']) == (model, 1500.0, 8.0)
    assert main(['plot', str(run)]) == 0
    png = run.with_suffix('.png')
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 20000


def test_start_state_continues_a_run(tmp_path):
    """--start-state continues from the final state of an earlier run."""
    first, second = tmp_path / 'a.npz', tmp_path / 'b.npz'
    common = ['--speed-rpm', '2000', '--model', 'reduced']
    assert main(['simulate', *common, '--duration', '0.1', '--output', str(first)]) == 0
    assert main(['simulate', *common, '--duration', '0.1', '--output', str(second),
                 '--start-state', str(first)]) == 0
    with np.load(first) as a, np.load(second) as b:
        assert b['t'][0] == pytest.approx(a['t'][-1] + 1e-5)
        # Continuing joins smoothly: the first new sample is one step from the last old one.
        assert abs(b['y'][0] - a['y'][-1]) < 5 * np.abs(np.diff(a['y'])).max()


@pytest.mark.parametrize('args, words', [
    (['--speed-rpm', 'nan'], 'speed_rpm = nan is invalid: must be finite'),
    (['--speed-rpm', '-5'], 'speed_rpm = -5.0 is invalid: must be >= 0'),
    (['--load', '-1'], 'load_n = -1.0 is invalid: must be >= 0'),
    (['--duration', '0'], 'duration_s = 0.0 is invalid'),
])
def test_bad_input_gives_one_line_error(tmp_path, capsys, args, words):
    """Bad values exit 2 with one line naming the value and the limit."""
    rc = main(['simulate', '--output', str(tmp_path / 'r.npz'), *args])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and words in err and '\n' not in err


def test_unwritable_output_is_a_clear_error(tmp_path, capsys, monkeypatch):
    """An unwritable output path gives a one-line error before any simulating is done."""
    blocker = tmp_path / 'file'
    blocker.write_text('')
    ran = []
    monkeypatch.setattr(offline_cli, 'run_simulation', lambda *a: ran.append(a))
    rc = main(['simulate', '--duration', '10', '--output', str(blocker / 'run.npz')])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and 'error' in err and str(blocker) in err and '\n' not in err
    assert not ran
