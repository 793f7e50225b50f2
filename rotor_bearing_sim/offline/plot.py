"""Draw a run: time traces, orbit, and the spectrum with the VC frequency and its harmonics."""

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..analysis.plots import mark_frequency_lines
from ..analysis.spectrum import amplitude_spectrum
from ..core import BearingParams, geometry

# The spectrum and orbit use the second half of the run, past the start-up transient.
STEADY_FRACTION = 0.5


def plot_run(arrays: dict, meta: dict, path) -> Path:
    """Write a PNG of a run: x, y against time, the orbit, the spectrum of y."""
    params = BearingParams.from_dict({k: meta[k] for k in BearingParams.__dataclass_fields__})
    t = arrays['t']
    x_um = arrays['x'] * 1e6
    y_um = arrays['y'] * 1e6
    steady = slice(int(len(t) * STEADY_FRACTION), None)
    fig = Figure(figsize=(11, 8), layout='constrained')
    FigureCanvasAgg(fig)
    axes = fig.subplot_mosaic([['tx', 'orbit'], ['ty', 'orbit'], ['spec', 'spec']])
    axes['tx'].plot(t, x_um, lw=0.6)
    axes['tx'].set_ylabel('x (um)')
    axes['ty'].plot(t, y_um, lw=0.6, color='tab:orange')
    axes['ty'].set_ylabel('y (um)')
    axes['ty'].set_xlabel('time (s)')
    axes['orbit'].plot(x_um[steady], y_um[steady], lw=0.4)
    axes['orbit'].set_xlabel('x (um)')
    axes['orbit'].set_ylabel('y (um)')
    axes['orbit'].set_aspect('equal', adjustable='datalim')
    axes['orbit'].set_title('orbit (steady part)')
    dt = float(t[1] - t[0])
    spec = amplitude_spectrum(arrays['y'][steady], dt)
    f_vc = geometry.vc_frequency_hz(params.speed_rpm, params)
    f_max = min(6.5 * max(f_vc, 1.0), spec.frequency_hz[-1])
    shown = spec.frequency_hz <= f_max
    axes['spec'].semilogy(spec.frequency_hz[shown], spec.amplitude[shown] * 1e6, lw=0.7)
    mark_frequency_lines(axes['spec'], f_vc, geometry.shaft_frequency_hz(params.speed_rpm),
                         f_max)
    axes['spec'].set_xlabel(f'frequency (Hz), resolution {spec.resolution_hz:.3g} Hz, '
                            f'{spec.window} window')
    axes['spec'].set_ylabel('|Y| (um)')
    axes['spec'].legend(loc='upper right', fontsize=8)
    fig.suptitle(f'{params.model} model, {params.speed_rpm:g} rev/min, W = {params.load_n:g} N,'
                 f' gamma0 = {params.clearance_m * 1e6:g} um, f_VC = {f_vc:.1f} Hz')
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path
