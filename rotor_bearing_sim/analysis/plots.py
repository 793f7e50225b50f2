"""
Figures of a sweep: Fig. 5-style response, bifurcation diagram, detail figures.

Matplotlib's object API on the Agg canvas: no pyplot, no global backend state.
"""

from pathlib import Path
from typing import Optional, Sequence

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np

from rotor_bearing_sim.analysis.spectrum import amplitude_spectrum
from rotor_bearing_sim.core import geometry

LABEL_COLOURS = {'chaotic': 'tab:red', 'quasi-periodic': 'tab:orange',
                 'periodic-long': 'tab:purple', 'diverged': 'black'}
PERIOD_COLOURS = ('tab:green', 'tab:blue', 'tab:cyan', 'tab:olive')
UM = 1e6
HARMONICS_MARKED = 4


def label_colour(label: str) -> str:
    """Return the plot colour of a classification label."""
    if label.startswith('period-'):
        n = int(label.split('-')[1])
        return PERIOD_COLOURS[min(n, len(PERIOD_COLOURS)) - 1]
    return LABEL_COLOURS.get(label, 'grey')


def _save(fig: Figure, path) -> Path:
    """Render a figure to a PNG file and return its path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    return path


def plot_response(rows: Sequence[dict], path, title: str = '',
                  bands: Optional[Sequence[tuple]] = None) -> Path:
    """
    Plot peak-to-peak x and y against speed (Fig. 5 style) with the label of each speed.

    rows are sweep.csv rows; bands are optional (low_rpm, high_rpm, text) spans of the
    paper's Table 2, drawn as a strip under the curves.
    """
    rows = sorted(rows, key=lambda r: r['speed_rpm'])
    speed = np.array([r['speed_rpm'] for r in rows])
    ppx = np.array([r['pp_x_m'] for r in rows]) * UM
    ppy = np.array([r['pp_y_m'] for r in rows]) * UM
    fig = Figure(figsize=(10, 5.5))
    ax = fig.add_subplot(2, 1, 1)
    ax.plot(speed, ppx, '-', color='tab:blue', lw=1.0, label='pp x')
    ax.plot(speed, ppy, '--', color='tab:red', lw=1.0, label='pp y')
    ax.set_ylabel('peak-to-peak (um)')
    ax.set_title(title or 'Response against speed')
    ax.grid(alpha=0.3)
    ax.legend(loc='upper left')
    lab = fig.add_subplot(2, 1, 2, sharex=ax)
    for r in rows:
        lab.bar(r['speed_rpm'], 1.0, width=45.0, bottom=1.0, color=label_colour(r['label']))
    names = sorted({r['label'] for r in rows}, key=lambda s: (not s.startswith('period'), s))
    for name in names:
        lab.bar(np.nan, 0, color=label_colour(name), label=name)
    if bands:
        for i, (lo, hi, text) in enumerate(bands):
            lab.axvspan(lo - 25.0, hi + 25.0, ymin=0.05, ymax=0.45,
                        color='0.85' if i % 2 else '0.65')
            lab.text(0.5 * (lo + hi), 0.45, text, ha='center', va='center', fontsize=7,
                     rotation=90)
    lab.set_ylim(0.0, 2.0)
    lab.set_yticks([0.5, 1.5], ['Table 2', 'ours'] if bands else ['', 'ours'])
    lab.set_xlabel('shaft speed (rev/min)')
    lab.legend(loc='upper center', bbox_to_anchor=(0.5, -0.35), ncol=6, fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


def plot_bifurcation(sections: Sequence[tuple], path, title: str = '') -> Path:
    """Plot section y against speed; sections are (speed_rpm, (n, 4) points) pairs."""
    fig = Figure(figsize=(10, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    for speed, pts in sections:
        pts = np.asarray(pts)
        if pts.size:
            ax.plot(np.full(pts.shape[0], speed), pts[:, 2] * UM, ',', color='k', alpha=0.6)
    ax.set_xlabel('shaft speed (rev/min)')
    ax.set_ylabel('y at the Poincare section (um)')
    ax.set_title(title or 'Bifurcation diagram (section y against speed)')
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def mark_frequency_lines(ax, f_vc: float, f_shaft: float, f_max: float) -> None:
    """Mark the VC frequency, its harmonics and the shaft frequency on a spectrum."""
    for k in range(1, HARMONICS_MARKED + 1):
        if k * f_vc <= f_max:
            ax.axvline(k * f_vc, color='tab:red', lw=0.6, ls='--',
                       label='VC and harmonics' if k == 1 else None)
    if f_shaft <= f_max:
        ax.axvline(f_shaft, color='tab:green', lw=0.6, ls=':', label='shaft')


def _frame_section(ax, u: np.ndarray, v: np.ndarray, span_u: float, span_v: float) -> None:
    """Keep a section that collapses to a few points readable: frame it at 10 % of the orbit."""
    ax.ticklabel_format(useOffset=False)
    for values, span, setter in ((u, span_u, ax.set_xlim), (v, span_v, ax.set_ylim)):
        if values.size and span > 0.0 and np.ptp(values) < 0.1 * span:
            centre = 0.5 * (values.max() + values.min())
            setter(centre - 0.05 * span, centre + 0.05 * span)


def plot_detail(result: dict, params, path, title: str = '') -> Path:
    """
    Plot a detail figure of one speed: Poincare maps, spectra, orbit, time history.

    result is a run_speed result with keep_series=True; params the BearingParams of the run.
    Spectra use a Hann window; the resolution is printed in the axis title.
    """
    series = result['series']
    pts = np.asarray(result['section'])
    speed = result['speed_rpm']
    f_vc = geometry.vc_frequency_hz(speed, params)
    f_shaft = geometry.shaft_frequency_hz(speed)
    dt = float(series['t'][1] - series['t'][0])
    fig = Figure(figsize=(12, 7.5))
    axes = fig.subplots(2, 3)
    for col, (name, pos, vel) in enumerate((('x', 0, 1), ('y', 2, 3))):
        ax = axes[0, col]
        ax.plot(pts[:, pos] * UM, pts[:, vel] * 1e3, '.', ms=2.0, color='k')
        _frame_section(ax, pts[:, pos] * UM, pts[:, vel] * 1e3,
                       np.ptp(series[name]) * UM, np.ptp(series['v' + name]) * 1e3)
        ax.set_xlabel(f'{name} (um)')
        ax.set_ylabel(f'd{name}/dt (mm/s)')
        ax.set_title(f'Poincare map ({len(pts)} points, per {result.get("strobe_kind", "VC")} '
                     'period)', fontsize=9)
        spec = amplitude_spectrum(series[name], dt, window='hann')
        f_max = min(HARMONICS_MARKED * f_vc * 1.25, spec.frequency_hz[-1])
        keep = spec.frequency_hz <= f_max
        sax = axes[1, col]
        sax.semilogy(spec.frequency_hz[keep], spec.amplitude[keep] * UM + 1e-9, lw=0.7)
        mark_frequency_lines(sax, f_vc, f_shaft, f_max)
        sax.set_xlabel('frequency (Hz)')
        sax.set_ylabel(f'{name} amplitude (um)')
        sax.set_title(f'spectrum of {name}, Hann, resolution {spec.resolution_hz:.2f} Hz',
                      fontsize=9)
        sax.legend(fontsize=7, loc='upper right')
    orbit = axes[0, 2]
    orbit.plot(series['x'] * UM, series['y'] * UM, lw=0.3, color='tab:blue')
    orbit.set_xlabel('x (um)')
    orbit.set_ylabel('y (um)')
    orbit.set_title('orbit', fontsize=9)
    orbit.set_aspect('equal', adjustable='datalim')
    hist = axes[1, 2]
    t = series['t']
    window = t <= t[0] + min(0.1, t[-1] - t[0])
    hist.plot(t[window], series['y'][window] * UM, lw=0.6, label='y')
    hist.plot(t[window], series['x'][window] * UM, lw=0.6, label='x')
    hist.set_xlabel('t (s)')
    hist.set_ylabel('displacement (um)')
    hist.legend(fontsize=7)
    hist.set_title('time history (first 0.1 s of the record)', fontsize=9)
    fig.suptitle(title or (f'{speed:.0f} rev/min: {result["label"]}, f_VC = {f_vc:.1f} Hz, '
                           f'lambda = {result["lyapunov_per_s"]:.3g} 1/s, '
                           f'K = {result["k01"]:.2f}'), fontsize=10)
    fig.tight_layout()
    return _save(fig, path)
