"""Margins and poles of discrete loops (python-control objects): a MIMO
loop broken at one channel, gain and phase margins found on a grid and
refined, the closed loop's bandwidth, the joint gain margin of all channels
together, discrete poles as continuous rates."""

from __future__ import annotations

import math

import control
import numpy as np
import scipy.optimize

__all__ = ["loop_at_input", "loop_margins", "continuous_poles", "bandwidth_hz",
           "joint_gain_margin_db", "frequency_response"]


def loop_at_input(loop: control.StateSpace, channel: int) -> control.StateSpace:
    """The SISO loop seen at input ``channel`` of the MIMO ``loop`` with the
    other channels closed (negative feedback): break the loop there, inject,
    and read what comes back."""
    others = np.eye(loop.ninputs)
    others[channel, channel] = 0.0
    closed = control.feedback(loop, others)
    return closed[channel, channel]


def frequency_response(loop: control.StateSpace, frequencies_hz):
    """``loop`` at ``exp(2 pi j f T)``, flattened: python-control's own sum
    ``C (zI - A)^-1 B + D``, its per-frequency solves done as one stacked
    solve (the same LAPACK call on the same matrices, so the same bits,
    several times faster); at a pole, python-control's own values."""
    z = np.exp(2j * math.pi * np.asarray(frequencies_hz, float) * loop.dt)
    if loop.nstates < 2:
        return np.asarray(loop(z)).reshape(-1)
    try:
        states = np.linalg.solve(z[:, None, None] * np.eye(loop.nstates) - loop.A, loop.B)
    except np.linalg.LinAlgError:
        return np.asarray(loop(z)).reshape(-1)
    return np.moveaxis(loop.C @ states + loop.D, 0, -1).reshape(-1)


def _crossings(function, grid, values):
    """Roots of ``function`` (``values`` on ``grid``): every sign change,
    refined by Brent's method."""
    roots = []
    for k in np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0):
        roots.append(scipy.optimize.brentq(function, grid[k], grid[k + 1], xtol=1e-13,
                                           rtol=1e-14))
    return roots


def loop_margins(loop: control.StateSpace, *, points: int = 400) -> dict:
    """Gain and phase margins of a SISO discrete ``loop`` (negative feedback).

    Phase crossings are the frequencies where ``Im L = 0`` with ``Re L < 0``
    (the Nyquist frequency, where ``L`` is real, included); gain crossings
    where ``|L| = 1``; both found on a grid up to the Nyquist frequency and
    refined by Brent's method on python-control's frequency response.
    (python-control's ``stability_margins`` reports spurious crossings on
    these loops: their realisations hold near pole-zero cancellations.)

    Returns ``gain_margin_db``: how far the gain may rise before the loop
    goes unstable (the nearest phase crossing below 0 dB), ``inf`` if never;
    ``lower_gain_margin_db`` (negative, or None): how far it may fall, for a
    loop whose open loop is unstable; ``phase_margin_deg``: the smallest at
    any gain crossing; and the crossing frequencies [Hz].
    """
    nyquist = 0.5 / loop.dt
    grid = np.unique(np.concatenate([np.logspace(-4, math.log10(nyquist), points),
                                     np.linspace(nyquist / points, nyquist, points)]))
    grid = grid[grid < nyquist]

    def response(f):
        return complex(frequency_response(loop, [f])[0])

    values = frequency_response(loop, grid)
    phase_crossings = [f for f in _crossings(lambda f: response(f).imag, grid, values.imag)
                       if response(f).real < 0.0]
    at_nyquist = response(nyquist)
    if at_nyquist.real < 0.0:
        phase_crossings.append(nyquist)
    gains = [(1.0 / abs(response(f)), f) for f in phase_crossings]
    upper = [g for g in gains if g[0] > 1.0]
    lower = [g for g in gains if g[0] < 1.0]
    gain = min(upper) if upper else (math.inf, math.nan)
    gain_crossings = _crossings(lambda f: abs(response(f)) - 1.0, grid, np.abs(values) - 1.0)
    phases = [(180.0 + math.degrees(np.angle(response(f))), f) for f in gain_crossings]
    phases = [((p + 180.0) % 360.0 - 180.0, f) for p, f in phases]
    phase = min(phases, key=lambda p: abs(p[0])) if phases else (math.inf, math.nan)
    return {
        "gain_margin_db": 20.0 * math.log10(gain[0]) if np.isfinite(gain[0]) else math.inf,
        "phase_crossover_hz": gain[1],
        "lower_gain_margin_db": 20.0 * math.log10(max(lower)[0]) if lower else None,
        "phase_margin_deg": float(phase[0]),
        "gain_crossover_hz": phase[1],
    }


def continuous_poles(poles, period: float) -> np.ndarray:
    """Discrete poles ``z`` as ``ln(z) / T`` [rad/s] (a pole at the origin,
    a pure delay, as the smallest positive magnitude's logarithm)."""
    z = np.asarray(poles, complex)
    magnitude = np.maximum(np.abs(z), np.finfo(float).tiny)
    return (np.log(magnitude) + 1j * np.angle(z)) / period


def bandwidth_hz(system: control.StateSpace, *, points: int = 400) -> float:
    """Lowest frequency [Hz] where ``|T|`` falls 3 dB below its DC gain (the
    Nyquist frequency when it never does)."""
    nyquist = 0.5 / system.dt
    level = abs(complex(np.asarray(system(1.0)).reshape(-1)[0])) * 10 ** (-3.0 / 20.0)
    grid = np.logspace(-3, math.log10(nyquist), points)
    values = np.abs(frequency_response(system, grid)) - level
    below = np.flatnonzero(values < 0.0)
    if not below.size:
        return nyquist
    k = below[0]
    if k == 0:
        return float(grid[0])
    return float(scipy.optimize.brentq(
        lambda f: abs(complex(frequency_response(system, [f])[0])) - level, grid[k - 1], grid[k],
        xtol=1e-12))


def joint_gain_margin_db(loop: control.StateSpace, *, upper: float = 1e4) -> float:
    """How far [dB] every channel's gain may rise together before the MIMO
    ``loop`` (negative unity feedback) goes unstable: bisection on the
    closed loop's spectral radius."""

    def radius(k):
        return float(np.max(np.abs(control.feedback(k * loop, np.eye(loop.noutputs)).poles())))

    if radius(1.0) >= 1.0:
        return -math.inf
    low, high = 1.0, 2.0
    while radius(high) < 1.0:
        low, high = high, 2.0 * high
        if high > upper:
            return math.inf
    for _ in range(25):  # to a ratio of 2^(2^-25): 2e-8
        middle = math.sqrt(low * high)
        low, high = (middle, high) if radius(middle) < 1.0 else (low, middle)
    return 20.0 * math.log10(low)
