"""Physics core of rotor_bearing_sim: parameters, jitted kernels, the simulator. No ROS."""

from . import geometry
from .errors import BearingSimError, DivergenceError, ParameterError
from .params import BearingParams
from .simulator import BearingSimulator, SimOutput

__all__ = ['BearingParams', 'BearingSimError', 'BearingSimulator', 'DivergenceError',
           'ParameterError', 'SimOutput', 'geometry']
