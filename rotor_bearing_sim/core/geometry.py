"""Kinematic frequencies of the bearing: shaft, cage, varying compliance (VC), defects."""

import math

from .params import BearingParams


def rpm_to_rad_s(speed_rpm: float) -> float:
    """Convert a speed in rev/min to rad/s (a scalar or an array)."""
    return speed_rpm * 2.0 * math.pi / 60.0


def cage_speed_ratio(params: BearingParams) -> float:
    """Cage speed over shaft speed for a stationary outer race (Eq. 8)."""
    return 0.5 * (1.0 - params.roller_radius_m / params.pitch_radius_m)


def cage_speed_rad_s(shaft_speed_rad_s: float, params: BearingParams) -> float:
    """Cage angular speed for a given shaft speed."""
    return shaft_speed_rad_s * cage_speed_ratio(params)


def shaft_frequency_hz(speed_rpm: float) -> float:
    """Shaft rotation frequency."""
    return speed_rpm / 60.0


def cage_frequency_hz(speed_rpm: float, params: BearingParams) -> float:
    """Cage rotation frequency (fundamental train frequency)."""
    return shaft_frequency_hz(speed_rpm) * cage_speed_ratio(params)


def vc_frequency_hz(speed_rpm: float, params: BearingParams) -> float:
    """Varying-compliance frequency Nb * f_cage (Eq. 9), also the outer-race defect frequency."""
    return params.n_rollers * cage_frequency_hz(speed_rpm, params)


def inner_race_defect_frequency_hz(speed_rpm: float, params: BearingParams) -> float:
    """Ball-pass frequency of the inner race: Nb * (f_shaft - f_cage)."""
    return params.n_rollers * (shaft_frequency_hz(speed_rpm)
                               - cage_frequency_hz(speed_rpm, params))
