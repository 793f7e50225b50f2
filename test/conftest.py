# Copyright 2026 rotor_bearing_sim developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Shared fixtures of the physics verification tests: parameters and a core runner."""

from pathlib import Path
import sys

import numpy as np
import pytest

TEST_DIR = Path(__file__).resolve().parent
CONFIG_PATH = TEST_DIR.parent / 'config' / 'harsha2005.yaml'
if str(TEST_DIR) not in sys.path:
    sys.path.insert(0, str(TEST_DIR))


def load_params():
    """Return the project parameters (config/harsha2005.yaml, else BearingParams())."""
    from rotor_bearing_sim.core import BearingParams
    if CONFIG_PATH.exists():
        return BearingParams.from_yaml(CONFIG_PATH)
    return BearingParams()


def run_core(params, model: str, duration_s: float, speed_rpm: float, load_n: float = None,
             decimate: int = 1):
    """Run the core from its initial state (n_steps rounded to decimate); return (out, sim)."""
    from rotor_bearing_sim.core import BearingSimulator
    load_n = float(params.load_n if load_n is None else load_n)
    # The initial acceleration is computed from the parameters' speed and load, so they are
    # set to the run's values (else the first step starts from an inconsistent state).
    params = params.replace(speed_rpm=float(speed_rpm), load_n=load_n)
    sim = BearingSimulator(params, model=model)
    n_steps = int(round(duration_s / params.dt_s / decimate)) * decimate
    out = sim.advance(n_steps=n_steps, speed_rpm=float(speed_rpm), load_n=load_n,
                      decimate=decimate)
    assert sim.status == 'running', sim.message
    assert np.all(np.isfinite(out.y))
    return out, sim


@pytest.fixture(scope='session')
def params():
    """Project parameters, loaded once per session."""
    return load_params()
