"""rotor_bearing_sim: a virtual rolling bearing for ROS 2."""

__version__ = '0.1.0'
