"""The main job on its built-in default scenario (`make demo`)."""

from pathlib import Path
import sys

from .cli import main as bearing_sim

RUNS = Path('runs')


def main() -> int:
    """Simulate the paper's Section 4 case at 1500 rev/min for 1 s and plot it."""
    run = RUNS / 'demo.npz'
    # The built-in defaults are config/harsha2005.yaml (test_core_params checks they agree).
    rc = bearing_sim(['simulate', '--speed-rpm', '1500', '--duration', '1.0',
                      '--output', str(run)])
    return rc or bearing_sim(['plot', str(run)])


if __name__ == '__main__':
    sys.exit(main())
