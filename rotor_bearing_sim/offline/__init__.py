"""Offline runs of the core model: simulate to .npz, plot a run. No ROS."""

from .run import load_run, run_simulation, save_run

__all__ = ['load_run', 'run_simulation', 'save_run']
