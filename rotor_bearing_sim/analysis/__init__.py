"""Nonlinear analysis: Poincare sections, spectra, chaos tests, speed sweeps. No ROS."""

from rotor_bearing_sim.analysis.classify import Classification, classify_response
from rotor_bearing_sim.analysis.lyapunov import BearingStepper, largest_lyapunov
from rotor_bearing_sim.analysis.periodicity import detect_period
from rotor_bearing_sim.analysis.poincare import poincare_section, PoincareSection
from rotor_bearing_sim.analysis.spectrum import amplitude_spectrum, Spectrum
from rotor_bearing_sim.analysis.zero_one import zero_one_test

__all__ = ['BearingStepper', 'Classification', 'PoincareSection', 'Spectrum',
           'amplitude_spectrum', 'classify_response', 'detect_period', 'largest_lyapunov',
           'poincare_section', 'zero_one_test']
