"""Tests of the Table 2 comparison rules of the reproduction script."""

from rotor_bearing_sim.analysis.reproduction import (agrees, band_of, compare_bands,
                                                     speed_agreement, TABLE2)


def row(speed, label, lam=0.0):
    """Return a minimal sweep row."""
    return {'speed_rpm': float(speed), 'label': label, 'lyapunov_per_period': lam,
            'pp_x_m': 1e-6, 'pp_y_m': 1e-6}


def test_bands_cover_table_2_and_leave_its_gaps():
    """Speeds map to their Table 2 band; speeds between bands map to none."""
    assert TABLE2[band_of(500.0)][2] == 'stable period-1'
    assert TABLE2[band_of(1900.0)][2].startswith('period-1 unstable')
    assert TABLE2[band_of(8200.0)][2] == 'chaotic nature decreasing'
    assert TABLE2[band_of(10500.0)][3] == 'periodic'
    for gap in (1925.0, 2250.0, 2300.0, 5650.0, 6900.0, 6950.0, 8250.0, 8450.0):
        assert band_of(gap) is None, gap


def test_agreement_rules():
    """Chaotic needs chaos; period-1 unstable refuses both period-1 and chaos."""
    assert agrees('chaotic', 'chaotic') and not agrees('chaotic', 'period-2')
    assert agrees('period-1', 'period-1') and not agrees('period-1', 'period-2')
    assert agrees('periodic', 'period-3') and not agrees('periodic', 'chaotic')
    assert agrees('unstable-period', 'period-2')
    assert not agrees('unstable-period', 'period-1')
    assert not agrees('mixed', 'chaotic') and agrees('mixed', 'quasi-periodic')
    assert agrees('transition', 'chaotic') and not agrees('transition', 'period-1')


def test_band_verdicts_follow_the_share_of_agreeing_speeds():
    """A band with all speeds right agrees, a third partly, none disagrees."""
    rows = [row(s, 'chaotic', 0.5) for s in (2400, 2450, 2500)]
    rows += [row(s, 'period-1', -1.0) for s in (5700, 5750, 5800)]
    rows += [row(s, 'chaotic', 0.5) for s in (1000, 1050)] + [row(1100, 'period-2', -0.1)]
    verdicts = {b['paper']: b for b in compare_bands(rows)}
    assert verdicts['chaotic']['verdict'] == 'agree'
    assert verdicts['periodic']['verdict'] == 'agree'
    unstable = verdicts['period-1 unstable (VC and harmonics)']
    assert unstable['verdict'] == 'partly' and unstable['agree_n'] == 1
    assert 'chaotic (lambda > 0)' in unstable['reason']
    assert speed_agreement(rows) == (7, 9)
