"""Tests of the sweep engine: csv, resume, interrupt, process pool, Dask, command line."""

import csv

import numpy as np
import pytest

from rotor_bearing_sim.analysis import sweep_cli
from rotor_bearing_sim.analysis.sweep import (CSV_COLUMNS, load_section, read_sweep_csv,
                                              run_speed, run_sweep, speed_grid, SweepSettings,
                                              TIMING_COLUMNS)
from rotor_bearing_sim.core import BearingParams

SPEEDS = [2000.0, 4000.0, 6000.0, 8000.0]
SETTINGS = SweepSettings(model='reduced', transient_s=0.1, record_s=0.1)


@pytest.fixture(scope='module')
def params():
    """Return the default (Section 4) parameters."""
    return BearingParams()


@pytest.fixture(scope='module')
def serial_rows(params, tmp_path_factory):
    """Run the small sweep serially once."""
    out = tmp_path_factory.mktemp('serial')
    return run_sweep(params, SPEEDS, SETTINGS, out, workers=1, progress=False), out


def physics(rows):
    """Return rows without the machine-dependent columns, sorted by speed."""
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS}
            for r in sorted(rows, key=lambda r: r['speed_rpm'])]


def same(a, b):
    """Return whether two lists of rows hold the same values (nan equal to nan)."""
    if len(a) != len(b):
        return False
    for ra, rb in zip(physics(a), physics(b)):
        for key in ra:
            va, vb = ra[key], rb[key]
            if isinstance(va, float) and np.isnan(va) and np.isnan(vb):
                continue
            if va != vb:
                return False
    return True


def test_speed_grid_is_inclusive_and_checked():
    """The Fig. 5 grid has 201 speeds; a zero step is refused."""
    grid = speed_grid(500, 10500, 50)
    assert grid.size == 201 and grid[0] == 500.0 and grid[-1] == 10500.0
    with pytest.raises(ValueError, match='step = 0'):
        speed_grid(500, 1000, 0)


def test_csv_written_with_the_columns_and_sections(serial_rows):
    """sweep.csv has the issue's columns, one row per speed; sections are saved."""
    rows, out = serial_rows
    with (out / 'sweep.csv').open() as f:
        header = next(csv.reader(f))
    assert tuple(header) == CSV_COLUMNS
    assert header[:6] == ['speed_rpm', 'pp_x_m', 'pp_y_m', 'period', 'lyapunov_per_s',
                          'label']
    assert [r['speed_rpm'] for r in rows] == SPEEDS
    for r in rows:
        assert r['status'] == 'ok' and r['pp_y_m'] > 0.0 and r['label']
        pts, state = load_section(out, r['speed_rpm'])
        assert pts.shape == (r['section_points'], 4) and state is not None


def test_rows_are_those_of_the_pure_function(serial_rows, params):
    """A csv row holds what run_speed returns for that speed."""
    rows, _ = serial_rows
    direct = run_speed(params.to_dict(), SPEEDS[1], SETTINGS.to_dict())
    assert rows[1]['pp_x_m'] == direct['pp_x_m']
    assert rows[1]['lyapunov_per_s'] == direct['lyapunov_per_s']
    assert rows[1]['label'] == direct['label']


def test_resume_skips_speeds_already_in_the_csv(params, serial_rows, tmp_path):
    """A sweep over a subset, then over all speeds, computes only the missing ones."""
    run_sweep(params, SPEEDS[:2], SETTINGS, tmp_path, workers=1, progress=False)
    computed = []
    rows = run_sweep(params, SPEEDS, SETTINGS, tmp_path, workers=1, progress=False,
                     on_result=lambda r: computed.append(r['speed_rpm']))
    assert computed == SPEEDS[2:]
    assert same(rows, serial_rows[0])
    again = []
    run_sweep(params, SPEEDS, SETTINGS, tmp_path, workers=1, progress=False,
              on_result=lambda r: again.append(r))
    assert again == []
    assert len(read_sweep_csv(tmp_path / 'sweep.csv')) == len(SPEEDS)


def test_interrupt_keeps_finished_rows_and_rerun_completes(params, serial_rows, tmp_path):
    """A KeyboardInterrupt after the first speed keeps its row; rerunning does the rest."""
    def stop(_):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(params, SPEEDS, SETTINGS, tmp_path, workers=1, progress=False,
                  on_result=stop)
    kept = read_sweep_csv(tmp_path / 'sweep.csv')
    assert [r['speed_rpm'] for r in kept] == SPEEDS[:1]
    rows = run_sweep(params, SPEEDS, SETTINGS, tmp_path, workers=1, progress=False)
    assert same(rows, serial_rows[0])


def test_process_pool_gives_the_serial_rows(params, serial_rows, tmp_path):
    """Two worker processes write the same rows as the serial run."""
    rows = run_sweep(params, SPEEDS, SETTINGS, tmp_path, workers=2, progress=False)
    assert same(rows, serial_rows[0])


def test_dask_local_cluster_gives_the_serial_rows(params, serial_rows, tmp_path):
    """A distributed.LocalCluster, given by its address as --dask does, gives the same rows."""
    distributed = pytest.importorskip('distributed')
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        rows = run_sweep(params, SPEEDS, SETTINGS, tmp_path, dask=cluster.scheduler_address,
                         progress=False)
        with distributed.Client(cluster) as client:
            again = run_sweep(params, SPEEDS, SETTINGS, tmp_path / 'client', dask=client,
                              progress=False)
    assert same(rows, serial_rows[0])
    assert same(again, serial_rows[0])


def test_continuation_starts_each_speed_from_the_previous_state(params, tmp_path):
    """With continuation the second speed starts where the first ended."""
    st = SweepSettings(model='reduced', transient_s=0.05, record_s=0.05, continuation=True)
    rows = run_sweep(params, SPEEDS[:2], st, tmp_path, progress=False)
    first = run_speed(params.to_dict(), SPEEDS[0], st.to_dict())
    second = run_speed(params.to_dict(), SPEEDS[1], st.to_dict(),
                       initial_state=first['final_state'])
    assert rows[1]['pp_x_m'] == second['pp_x_m']
    fresh = run_speed(params.to_dict(), SPEEDS[1], st.to_dict())
    assert fresh['pp_x_m'] != second['pp_x_m']


def test_command_line_writes_csv_and_figures(tmp_path, capsys):
    """`bearing_sim sweep` writes sweep.csv, response, bifurcation and detail figures."""
    code = sweep_cli.main(['--from', '1000', '--to', '3000', '--step', '1000',
                           '--transient', '0.05', '--record', '0.1', '--workers', '1',
                           '--output', str(tmp_path), '--detail', '2000', '--quiet'])
    assert code == 0
    for name in ('sweep.csv', 'response.png', 'bifurcation.png', 'detail_2000rpm.png',
                 'settings.yaml'):
        assert (tmp_path / name).stat().st_size > 0, name
    assert '3 speeds in' in capsys.readouterr().out


def test_command_line_reports_bad_input_in_one_line(tmp_path, capsys):
    """A bad parameter override is one clear line on stderr and exit code 2."""
    code = sweep_cli.main(['--set', 'clearance_m=-1', '--output', str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert 'clearance_m' in err and '-1' in err and len(err.splitlines()) == 1
