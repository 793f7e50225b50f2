"""BearingParams: the Table 1 config loads, bad values are refused with a clear message."""

import math

import pytest

from rotor_bearing_sim.core import BearingParams, ParameterError

CONFIG = 'config/harsha2005.yaml'


def test_config_holds_section4_case():
    """config/harsha2005.yaml is Table 1 with gamma0 = 1 um, W = 6 N, c = 320 N s/m."""
    p = BearingParams.from_yaml(CONFIG)
    assert (p.n_rollers, p.waviness_lobes) == (8, 8)
    assert p.clearance_m == pytest.approx(1e-6)
    assert p.load_n == 6.0 and p.damping_n_s_per_m == 320.0
    assert p.waviness_amplitude_m == pytest.approx(2e-6)
    assert p.waviness_offset_m == pytest.approx(1e-6)
    assert p.effective_length_m == pytest.approx(8e-3)
    assert p.rotor_total_mass_kg == pytest.approx(0.69)


def test_contact_stiffness_from_eq13():
    """K = 56065.703 * l_eff**0.92 N/mm**1.08 for l_eff = 8 mm, about 3.796e5 N/mm**1.08."""
    p = BearingParams()
    k_n_mm = p.contact_stiffness / 1000.0 ** 1.08
    assert k_n_mm == pytest.approx(56065.703 * 8.0 ** 0.92, rel=1e-12)
    assert k_n_mm == pytest.approx(3.796e5, rel=2e-3)
    assert p.series_contact_stiffness == pytest.approx(p.contact_stiffness / 2 ** 1.08)


def test_geometry_counts_clearance_once():
    """R - r = 2 rho_r + gamma0 (MODEL_NOTES: the clearance is counted once)."""
    p = BearingParams(clearance_m=3e-6)
    gap = p.outer_raceway_radius_m - p.inner_raceway_radius_m - 2 * p.roller_radius_m
    assert gap == pytest.approx(3e-6, abs=1e-15)


@pytest.mark.parametrize('field, value, words', [
    ('rotor_mass_kg', 0.0, 'must be > 0'),
    ('roller_mass_kg', -0.06, 'must be > 0'),
    ('n_rollers', 2, 'must be in [3, 64]'),
    ('clearance_m', -1e-6, 'must be >= 0'),
    ('clearance_m', math.nan, 'must be finite'),
    ('load_n', -6.0, 'must be >= 0'),
    ('speed_rpm', math.inf, 'must be finite'),
    ('wavy_race', 'both', 'must be one of'),
    ('model', 'rigid', 'must be one of'),
    ('n_rollers', 8.5, 'must be an integer'),
])
def test_invalid_values_are_refused_with_name_and_limit(field, value, words):
    """Each invalid value raises ParameterError naming the field, the value and the limit."""
    with pytest.raises(ParameterError) as info:
        BearingParams().replace(**{field: value})
    message = str(info.value)
    assert field in message and words in message and repr(value) in message
    assert '\n' not in message


def test_unknown_parameter_is_refused():
    """A misspelt name is refused rather than ignored."""
    with pytest.raises(ParameterError, match='clearence_m.*unknown parameter'):
        BearingParams.from_dict({'clearence_m': 1e-6})


def test_yaml_under_ros_parameters_and_overrides(tmp_path):
    """A ROS params file (bearing: ros__parameters:) loads too; overrides win."""
    path = tmp_path / 'p.yaml'
    path.write_text('bearing:\n  ros__parameters:\n    load_n: 12.0\n    n_rollers: 10\n')
    p = BearingParams.from_yaml(path, clearance_m=2e-6)
    assert (p.load_n, p.n_rollers, p.clearance_m) == (12.0, 10, 2e-6)


def test_to_dict_round_trips():
    """to_dict gives every field in SI; from_dict restores an equal object."""
    p = BearingParams(speed_rpm=3000.0, model='reduced')
    d = p.to_dict()
    assert {'n_rollers', 'pitch_radius_m', 'roller_radius_m', 'clearance_m', 'load_n',
            'speed_rpm', 'dt_s', 'model'} <= set(d)
    assert BearingParams.from_dict(d) == p


def test_builtin_defaults_are_the_config():
    """BearingParams() is config/harsha2005.yaml, so the demo's default scenario is Table 1."""
    assert BearingParams() == BearingParams.from_yaml(CONFIG)
