"""Run the model offline for a duration and keep the result as an .npz file."""

import json
import math
from pathlib import Path
import time

import numpy as np

from .. import __version__
from ..core import BearingParams, BearingSimulator, ParameterError, SimOutput

# Chunk of steps per kernel call: bounds memory of the per-step outputs, ~30 MB at Nb = 8.
CHUNK_STEPS = 100_000


def run_simulation(params: BearingParams, duration_s: float, decimate: int = 1,
                   start_state: np.ndarray = None) -> tuple:
    """
    Simulate params.model at params.speed_rpm and params.load_n for duration_s.

    Returns (output, meta): the SimOutput of every decimate-th step and a dict of every
    parameter plus run figures (steps, Newton counters, wall time).
    """
    if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s)
            and duration_s > 0):
        raise ParameterError('duration_s', duration_s, 'must be a finite number > 0')
    n_steps = int(round(duration_s / params.dt_s))
    n_steps -= n_steps % decimate
    if n_steps < decimate:
        raise ParameterError('duration_s', duration_s,
                             f'must hold at least decimate = {decimate} steps of dt_s')
    sim = BearingSimulator(params)
    if start_state is not None:
        sim.set_state(start_state)
    sim.warm_up()
    chunk = max(decimate, CHUNK_STEPS - CHUNK_STEPS % decimate)
    parts = []
    start = time.perf_counter()
    done = 0
    while done < n_steps:
        n = min(chunk, n_steps - done)
        parts.append(sim.advance(n, params.speed_rpm, params.load_n, decimate))
        done += n
    wall_s = time.perf_counter() - start
    meta = {**params.to_dict(), 'duration_s': n_steps * params.dt_s, 'decimate': decimate,
            'steps': sim.steps, 'wall_time_s': wall_s,
            'newton_iterations_mean': sim.newton_iterations_total / max(sim.steps, 1),
            'newton_iterations_max': sim.newton_iterations_max,
            'nonconverged_steps': sim.nonconverged_steps,
            'package_version': __version__}
    return SimOutput.concatenate(parts), meta, sim.state


def save_run(path, output: SimOutput, meta: dict, final_state: np.ndarray) -> Path:
    """Write a run to .npz: the output arrays, `meta` as a JSON string, and `state`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = output.as_arrays()
    with open(path, 'wb') as f:
        np.savez_compressed(f, meta=np.array(json.dumps(meta)), state=final_state, **arrays)
    return path


def load_run(path) -> tuple:
    """Read a run written by save_run: (arrays dict, meta dict)."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files if name != 'meta'}
        meta = json.loads(str(data['meta']))
    return arrays, meta
