"""Acceptance metrics of closed-loop runs (definitions as in docs/controller.md).

- v: the plant's true tip deflection (sum of the modes), m.
- T0 = 1/f0 of the simulated plant at the run's length and cage mass.
- the lever is *active* where its position is non-zero and the deadman pressed.
- *the reference stops*: the first cycle at or after the lever's last return to zero
  (the cycle after its last active cycle) at which the trajectory generator's
  reference is at rest; for a run whose lever never moves, the first cycle.
- *peak*: max |v| over the whole run.
- *residual* (of a run, after a delay d): max |v| from the reference's stop + d to the
  end of the run.
- *first swing*: max |v| from the lever's first active cycle over one T0.
- *settling time* below a threshold after t: the time from t until |v| stays below
  the threshold to the end of the run (inf if it never does).
- *stable*: every signal finite and the sway not growing: the peak over the last T0
  is below 1 mm or not above the peak over the T0 before it.
- applied rate: max |dphi_A| of the plant.
- estimate error: RMS over a time window of (estimate - v0), v0 the fundamental's
  true tip deflection; the raw strain gauge enters converted to deflection.
- spectral peaks: Hann-windowed (a transient: unwindowed), zero-padded FFT magnitude
  of a signal, the largest bin within +-25 % of an expected frequency, refined by a
  parabola through the log magnitudes of the three bins around it.
- half-move delay: the time the cage angle (phi + v / L) passes the middle of its move
  after a leading angle does (the reference, or the lever's ideal angle: start +
  integral of the lever, scaled to end where the reference comes to rest), both
  crossings linearly interpolated.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from tools.errors import UserError

if TYPE_CHECKING:
    from tools.core.loop import RunResult

_STILL_M = 1e-3  # sway below this counts as not growing (noise floor)


def lever_active(result: RunResult) -> np.ndarray:
    """Per cycle: lever non-zero with the deadman pressed."""
    return (result.lever != 0.0) & result.deadman


def reference_stop_index(result: RunResult) -> int:
    """Cycle at which the reference stops (see the module doc); UserError (exit 2) if it
    does not stop within the run: the figures after the stop need the stop."""
    active = np.flatnonzero(lever_active(result))
    start = active[-1] + 1 if active.size else 0
    at_rest = np.flatnonzero(result.reference_at_rest[start:])
    if not at_rest.size:
        raise UserError(
            f"the reference does not stop within the run ({result.t[-1]:.2f} s): release the lever earlier or "
            "lengthen the run (duration_s of the scenario file)")
    return int(start + at_rest[0])


def reference_stop_time(result: RunResult) -> float:
    """t (s) at which the reference stops."""
    return float(result.t[reference_stop_index(result)])


def crossing_time(t: np.ndarray, signal: np.ndarray, level: float) -> float:
    """First time (s, linear interpolation) at which ``signal`` passes ``level``; nan if never."""
    above = (signal - level) * np.sign(signal[-1] - signal[0]) >= 0.0
    index = int(np.argmax(above))
    if not above[index]:
        return math.nan
    if index == 0:
        return float(t[0])
    s0, s1 = signal[index - 1], signal[index]
    return float(t[index - 1] + (t[index] - t[index - 1]) * (level - s0) / (s1 - s0))


def half_move_delay(run: RunResult, leading: np.ndarray) -> float:
    """Delay (s) of the cage angle behind ``leading`` (rad) at half of the move."""
    cage = run.phi + run.v / run.scenario.length_m
    level = 0.5 * (leading[0] + leading[-1])
    return crossing_time(run.t, cage, level) - crossing_time(run.t, leading, level)


def lever_ideal_angle(run: RunResult) -> np.ndarray:
    """The angle the lever asks for: start + integral of the lever position, scaled so
    that it ends where the reference comes to rest (rad): the move without any delay."""
    lever = np.where(run.deadman, run.lever, 0.0)
    integral = np.concatenate(([0.0], np.cumsum(lever[:-1])))
    move = run.z_ref[-1, 0] - run.z_ref[0, 0]
    return run.z_ref[0, 0] + integral * (move / integral[-1] if integral[-1] else 0.0)


def peak(result: RunResult) -> float:
    """max |v| over the run (m)."""
    return peak_of(result.v)


def peak_of(sway: np.ndarray) -> float:
    """max |sway| (m) of a sampled record: the *peak* of any record of v (a bus run's truth too)."""
    return float(np.max(np.abs(sway)))


def residual(result: RunResult, delay_s: float = 0.0) -> float:
    """max |v| (m) from the reference's stop + delay_s to the end of the run."""
    return residual_of(result.t, result.v, reference_stop_time(result) + delay_s)


def residual_of(t: np.ndarray, sway: np.ndarray, from_s: float) -> float:
    """max |sway| (m) from ``from_s`` (s, on the record's times ``t``) to the end of the record:
    the *residual* of any record of v; ValueError if the record ends before ``from_s``."""
    start = t >= from_s - 1e-9
    if not start.any():
        raise ValueError(f"the run ends at {t[-1]:.2f} s, before {from_s:.2f} s (the reference's stop + delay): "
                         "lengthen the run")
    return float(np.max(np.abs(sway[start])))


def first_swing(result: RunResult) -> float:
    """max |v| (m) over one T0 from the lever's first active cycle."""
    active = np.flatnonzero(lever_active(result))
    if not active.size:
        raise ValueError("the lever never moves in this run: there is no first swing")
    start = result.t[active[0]]
    window = (result.t >= start) & (result.t <= start + result.period0_s)
    return float(np.max(np.abs(result.v[window])))


def settling_time(result: RunResult, threshold_m: float, after_s: float) -> float:
    """Time (s) from after_s until |v| stays below threshold_m to the run's end (inf if never)."""
    return settling_time_of(result.t, result.v, threshold_m, after_s)


def settling_time_of(t: np.ndarray, sway: np.ndarray, threshold: float, after_s: float) -> float:
    """Time (s) from after_s until |sway| stays below threshold to the end of the record
    (inf if never; 0 if it already does): settling time on sampled arrays, t in s."""
    later = t >= after_s
    above = np.flatnonzero(np.abs(sway[later]) >= threshold)
    if not above.size:
        return 0.0
    if above[-1] == np.count_nonzero(later) - 1:
        return math.inf
    return float(t[later][above[-1] + 1] - after_s)


def is_stable(result: RunResult) -> bool:
    """Finite signals and the sway over the last T0 not growing (see the module doc)."""
    signals = (result.v, result.u, result.v0_hat, result.phi)
    if not all(np.all(np.isfinite(signal)) for signal in signals):
        return False
    period = result.period0_s
    end = result.t[-1]
    last = np.max(np.abs(result.v[result.t > end - period]))
    before = np.max(np.abs(result.v[(result.t > end - 2 * period) & (result.t <= end - period)]))
    return bool(last < _STILL_M or last <= before)


def applied_rate(result: RunResult) -> float:
    """max |dphi_A| of the plant (rad/s)."""
    return float(np.max(np.abs(result.dphi)))


def estimate_error(result: RunResult, estimate: np.ndarray, start_s: float = 0.0,
                   end_s: float | None = None) -> float:
    """RMS (m) of estimate - v0 (the fundamental's true tip deflection) over [start_s, end_s]."""
    window = (result.t >= start_s) & (result.t <= (result.t[-1] if end_s is None else end_s))
    error = estimate[window] - result.v_modes[window, 0]
    return float(np.sqrt(np.mean(error * error)))


def spectral_peaks(signal: np.ndarray, ts_s: float, expected_hz: tuple[float, ...],
                   padding: int = 8, window: bool = True) -> list[tuple[float, float]]:
    """(frequency in Hz, magnitude) of the largest peak within +-25 % of each expected
    frequency; ``window``: Hann (a steady signal), else none (a transient that decays
    inside the record)."""
    samples = np.asarray(signal, dtype=float) - np.mean(signal)
    size = padding * samples.size
    weights = np.hanning(samples.size) if window else 1.0
    magnitude = np.abs(np.fft.rfft(samples * weights, n=size))
    return peaks_in_spectrum(np.fft.rfftfreq(size, ts_s), magnitude, expected_hz)


def peaks_in_spectrum(freqs: np.ndarray, magnitude: np.ndarray,
                      expected_hz: tuple[float, ...]) -> list[tuple[float, float]]:
    """(frequency in Hz, magnitude) of the largest peak of a magnitude spectrum on the evenly
    spaced ``freqs`` (Hz) within +-25 % of each expected frequency, refined between bins by
    a parabola through the log magnitudes (:func:`spectral_peaks`)."""
    found = []
    for expected in expected_hz:
        band = np.flatnonzero((freqs >= 0.75 * expected) & (freqs <= 1.25 * expected))
        if band.size < 3:
            raise ValueError(f"{expected:g} Hz cannot be resolved: the record is too short or the sampling too slow")
        k = int(band[np.argmax(magnitude[band])])
        if 0 < k < magnitude.size - 1:
            left, centre, right = np.log(magnitude[k - 1:k + 2] + 1e-300)
            curvature = left - 2 * centre + right
            shift = 0.5 * (left - right) / curvature if curvature < 0 else 0.0
        else:
            shift = 0.0
        found.append((float(freqs[k] + shift * (freqs[1] - freqs[0])), float(magnitude[k])))
    return found
