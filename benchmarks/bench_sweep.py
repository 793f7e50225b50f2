"""
Benchmark the Fig. 5 sweep: 201 speeds, 2 s simulated each, reduced model.

Prints a table and JSON (also written to benchmarks/results/bench_sweep.json): wall time,
simulated seconds per wall second, with the Lyapunov twin trajectory and without it.
"""

import argparse
import json
import os
from pathlib import Path
import platform
import sys
import tempfile
import time

from rotor_bearing_sim.analysis.sweep import run_sweep, speed_grid, SweepSettings
from rotor_bearing_sim.core import BearingParams

RESULTS = Path(__file__).resolve().parent / 'results' / 'bench_sweep.json'
TARGET_WALL_S = 120.0


def bench(params, speeds, settings, workers) -> dict:
    """Run one sweep into a fresh directory and return its timing figures."""
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        rows = run_sweep(params, speeds, settings, out, workers=workers, progress=False)
        wall = time.perf_counter() - start
    simulated = len(rows) * (settings.transient_s + settings.record_s)
    integrated = simulated + (len(rows) * settings.record_s if settings.lyapunov else 0.0)
    labels = {}
    for r in rows:
        key = 'period-n' if r['label'].startswith('period-') else r['label']
        labels[key] = labels.get(key, 0) + 1
    return {'lyapunov': settings.lyapunov, 'speeds': len(rows), 'workers': workers,
            'wall_s': round(wall, 2), 'simulated_s': simulated,
            'simulated_s_per_wall_s': round(simulated / wall, 2),
            'integrated_s_incl_twin': integrated,
            'integrated_s_per_wall_s': round(integrated / wall, 2),
            'steps_per_wall_s': round(integrated / params.dt_s / wall),
            'under_target': wall < TARGET_WALL_S, 'labels': labels}


def main(argv=None) -> int:
    """Run the benchmark and print the table and JSON."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--workers', type=int, default=os.cpu_count())
    parser.add_argument('--step', type=float, default=50.0, help='speed step, rev/min')
    parser.add_argument('--no-write', action='store_true', help='do not write the JSON file')
    args = parser.parse_args(argv)
    params = BearingParams()
    speeds = speed_grid(500.0, 10500.0, args.step)
    runs = []
    for lyapunov in (True, False):
        settings = SweepSettings(model='reduced', transient_s=1.0, record_s=1.0,
                                 lyapunov=lyapunov)
        runs.append(bench(params, speeds, settings, args.workers))
    print(f'Fig. 5 sweep, reduced model, {len(speeds)} speeds x 2 s simulated, '
          f'{args.workers} workers, {os.cpu_count()} cores (target < {TARGET_WALL_S:.0f} s)')
    print(f'{"lyapunov":>9} {"wall s":>8} {"sim s":>7} {"sim s/wall s":>13} '
          f'{"incl. twin s/wall s":>20} {"steps/s":>11}')
    for r in runs:
        print(f'{str(r["lyapunov"]):>9} {r["wall_s"]:>8.2f} {r["simulated_s"]:>7.0f} '
              f'{r["simulated_s_per_wall_s"]:>13.2f} {r["integrated_s_per_wall_s"]:>20.2f} '
              f'{r["steps_per_wall_s"]:>11.3g}')
    report = {'benchmark': 'bench_sweep', 'python': sys.version.split()[0],
              'machine': platform.machine(), 'cores': os.cpu_count(),
              'target_wall_s': TARGET_WALL_S, 'runs': runs,
              'date_utc': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}
    if not args.no_write:
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        RESULTS.write_text(json.dumps(report, indent=2) + '\n')
    print(json.dumps(report, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
