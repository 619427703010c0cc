"""Measurement chain: accelerometer response, background noise, interference, units.

Applied to the decimated housing acceleration (m/s^2). Real recordings differ from a
clean simulation mostly here: a broadband noise floor that healthy machines show too,
electrical line interference, tones from other machine elements, and the sensor's own
mounted resonance and sensitivity error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .physics.bearing import fast_length
from .schema import UNITS

G0 = 9.80665  # m/s^2 per g


@dataclass(frozen=True)
class Measurement:
    """One run's measurement chain (SI; noise levels in m/s^2 RMS)."""

    fs: float  # Hz
    gain: float = 1.0  # sensitivity error, multiplies the signal
    resonance_hz: float = 0.0  # mounted resonance; 0 = ideal sensor
    resonance_q: float = 20.0
    noise_rms: float = 0.0  # absolute broadband noise floor (m/s^2 RMS)
    snr_db: float | None = None  # if set, the SNR is capped here: noise >= signal RMS / 10^(snr/20)
    noise_modulation: float = 0.0  # depth of the noise's modulation at the shaft frequency
    shaft_hz: float = 0.0  # for the cyclostationary noise
    pink_fraction: float = 0.0  # share of the noise power given a 1/f spectrum
    line_hz: float = 50.0
    line_amplitude: float = 0.0  # m/s^2, fundamental; 2nd and 3rd harmonics at 1/2, 1/3
    tones_hz: tuple[float, ...] = ()  # gear-mesh-like tones
    tones_amplitude: tuple[float, ...] = ()  # m/s^2
    units: str = "m/s2"
    # what healthy real machines carry besides the bearing (all off by default):
    shaft_harmonics: float = 0.0  # m/s^2 of the 1x line; 2x..10x at random fractions, random phases
    rub_impacts: float = 0.0  # m/s^2 peak of once-per-revolution impacts (looseness, rub) ringing a resonance
    # more of that peak as a multiple of the recording's RMS (vibration and floor, before the machine's
    # background): an absolute rub is lost under a loud fault and rarely stands above a quiet machine's
    # floor, so a strong comb at every shaft order had been seen only in fault windows (round 37)
    rub_relative: float = 0.0
    ball_pass_modulation: float = 0.0  # noise modulation depth at BPFO: a sound bearing's ball-pass line
    bpfo_hz: float = 0.0  # for the ball-pass line
    impulse_rate_hz: float = 0.0  # mean rate of impacts at random times (no bearing order)
    impulse_amplitude: float = 0.0  # m/s^2 peak of those impacts
    background_resonances: int = 0  # structural resonances (1-10 kHz) that colour the noise floor
    line_sidebands: float = 0.0  # electrical line +- shaft sidebands, as a fraction of the line
    modulation_harmonics: float = 0.0  # largest depth of the noise's modulation at 2x-4x (misalignment, looseness)
    # noise modulation depth at ``other_source_hz``: the lone envelope line of another rotating part
    # (a belt, a fan, a second shaft) at an order that is no bearing's and no harmonic series of one
    other_source_modulation: float = 0.0
    other_source_hz: float = 0.0
    # the noise floor's spectral shape, where it is known (calibration from a machine's healthy
    # recordings): amplitude spectral density (any scale) at increasing frequencies (Hz); the
    # floor keeps its RMS. Empty: white/pink, with background_resonances.
    floor_f_hz: tuple[float, ...] = ()
    floor_amplitude: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.units not in UNITS:
            raise ValueError(f"measurement.units must be one of {UNITS}, got {self.units!r}")
        if self.gain <= 0 or self.noise_rms < 0 or self.line_amplitude < 0:
            raise ValueError("sensor gain must be > 0 and noise/interference levels >= 0")
        if len(self.tones_hz) != len(self.tones_amplitude):
            raise ValueError("tones_hz and tones_amplitude need the same length")
        if not 0 <= self.pink_fraction <= 1:
            raise ValueError("pink_fraction must be in [0, 1]")
        if not 0 <= self.noise_modulation <= 1:
            raise ValueError("noise_modulation must be in [0, 1]")
        if not 0 <= self.ball_pass_modulation <= 1:
            raise ValueError("ball_pass_modulation must be in [0, 1]")
        if not 0 <= self.modulation_harmonics <= 1:
            raise ValueError("modulation_harmonics must be in [0, 1]")
        if not 0 <= self.other_source_modulation <= 1 or self.other_source_hz < 0:
            raise ValueError("other_source_modulation must be in [0, 1] and other_source_hz >= 0")
        if len(self.floor_f_hz) != len(self.floor_amplitude) or len(self.floor_f_hz) == 1 or (
                self.floor_f_hz and (np.any(np.diff(self.floor_f_hz) <= 0) or min(self.floor_amplitude) < 0
                                     or max(self.floor_amplitude) <= 0)):
            raise ValueError("floor_f_hz must increase, with one amplitude >= 0 (not all 0) each, at least two")
        if min(self.shaft_harmonics, self.rub_impacts, self.rub_relative, self.impulse_rate_hz, self.impulse_amplitude,
               self.line_sidebands) < 0 or not 0 <= self.background_resonances <= 20:
            raise ValueError("machine background levels must be >= 0 and background_resonances 0-20")


def measure(x: np.ndarray, m: Measurement, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """Sensor output for the true acceleration ``x`` (m/s^2); returns (signal, achieved SNR dB)."""
    y = m.gain * np.asarray(x, dtype=float)
    if 0 < m.resonance_hz < 0.49 * m.fs:
        y = _resonance(y, m.fs, m.resonance_hz, m.resonance_q)
    y = y - y.mean()  # accelerometers are AC coupled
    sig_rms = float(np.sqrt(np.mean(y**2)))
    # the floor, raised where the machine's own vibration would exceed the SNR cap:
    # background noise of a real machine grows with its vibration level
    noise_rms = m.noise_rms if m.snr_db is None else max(m.noise_rms, sig_rms / 10 ** (m.snr_db / 20))
    noise = _noise(len(y), m.fs, noise_rms, m.pink_fraction, rng, m.floor_f_hz, m.floor_amplitude)
    t = np.arange(len(y)) / m.fs
    if not m.floor_f_hz and m.background_resonances > 0 and noise_rms > 0:
        noise = _resonant_floor(noise, m.fs, m.background_resonances, rng)
    noise = _modulated(noise, m.noise_modulation, m.shaft_hz, m.fs, rng)  # cyclostationary at the shaft frequency
    noise = _modulated(noise, m.ball_pass_modulation, m.bpfo_hz, m.fs, rng)  # a sound bearing's ball-pass line
    noise = _harmonic_modulation(noise, m.modulation_harmonics, m.shaft_hz, t, rng)
    noise = _modulated(noise, m.other_source_modulation, m.other_source_hz, m.fs, rng)  # another part's lone line
    lines = []  # (Hz, m/s^2, phase rad) of each sinusoid, summed at once by _sines
    if m.line_amplitude > 0:
        for k in (1, 2, 3):
            lines.append((k * m.line_hz, m.line_amplitude / k, rng.uniform(0, 2 * np.pi)))
        if m.line_sidebands > 0 and m.shaft_hz > 0:  # motor lines modulated by the rotor (eccentricity)
            for f in (m.line_hz - m.shaft_hz, m.line_hz + m.shaft_hz):
                if 0 < f < 0.5 * m.fs:
                    lines.append((f, m.line_sidebands * m.line_amplitude, rng.uniform(0, 2 * np.pi)))
    # the relative rub's peak is a multiple of the recording's RMS (the machine's vibration and floor)
    rub_ms2 = m.rub_impacts + (m.rub_relative * float(np.sqrt(np.mean((y + noise) ** 2))) if m.rub_relative else 0.0)
    interference = _machine_background(t, m, rub_ms2, rng)
    for f, a in zip(m.tones_hz, m.tones_amplitude):
        if f < 0.5 * m.fs:
            lines.append((f, a, rng.uniform(0, 2 * np.pi)))
    interference += _sines(len(y), m.fs, lines)
    disturbance = noise + interference
    d_rms = float(np.sqrt(np.mean(disturbance**2)))
    snr = 20 * math.log10(max(sig_rms, 1e-30) / d_rms) if d_rms > 0 else math.inf
    out = y + disturbance
    if m.units == "g":
        out = out / G0
    return out, snr


def _modulated(x: np.ndarray, depth: float, f_hz: float, fs: float, rng) -> np.ndarray:
    """``x`` amplitude-modulated at ``f_hz`` with ``depth`` and a random phase; no draw when off."""
    if depth <= 0 or f_hz <= 0:
        return x
    return x * (1 + _sines(len(x), fs, [(f_hz, depth, rng.uniform(0, 2 * np.pi) + np.pi / 2)]))  # cos = sin + pi/2


def _harmonic_modulation(x: np.ndarray, depth: float, shaft_hz: float, t: np.ndarray, rng) -> np.ndarray:
    """``x`` modulated at 2x, 3x and 4x the shaft frequency, each at a random share of ``depth`` and
    a random phase: the envelope lines of misalignment (2x) and looseness (a harmonic comb) that
    healthy machines show. The gain is kept >= 0. No draw when off."""
    if depth <= 0 or shaft_hz <= 0:
        return x
    gain = np.ones_like(t)
    for k in (2, 3, 4):
        gain += depth * rng.uniform(0.0, 1.0) * np.cos(2 * np.pi * k * shaft_hz * t + rng.uniform(0, 2 * np.pi))
    return x * np.maximum(gain, 0.0)


def _machine_background(t: np.ndarray, m: Measurement, rub_ms2: float, rng) -> np.ndarray:
    """Shaft harmonics, once-per-revolution rub impacts (peak ``rub_ms2``, m/s^2) and random impacts
    (m/s^2) at the sample times ``t``: what a healthy machine shows that is not its bearing. Draws
    nothing when all are off."""
    n = len(t)
    out = np.zeros(n)
    if m.shaft_harmonics > 0 and m.shaft_hz > 0:
        harmonics = []
        for k in range(1, 11):
            if k * m.shaft_hz >= 0.5 * m.fs:
                break
            amp = m.shaft_harmonics * (1.0 if k == 1 else rng.uniform(0.05, 0.8) / k ** rng.uniform(0.0, 1.0))
            harmonics.append((k * m.shaft_hz, amp, rng.uniform(0, 2 * np.pi)))
        out += _sines(n, m.fs, harmonics)
    if rub_ms2 > 0 and m.shaft_hz > 0:  # once per revolution at one shaft angle, random strength
        # locked to the shaft's angle (a loose part or a rub point strikes where the shaft is, each
        # impact off it by its own jitter of 0-2 % of a turn, drawn per record): a comb of sharp lines
        # at every shaft order. A random walk of the intervals (session 35 and before: 1 %) smeared the
        # comb at high orders, so a rig's coherent looseness comb near a fault order was never seen
        # as healthy (docs/SIM2REAL.md, round 36)
        turns = np.arange(int(n / m.fs * m.shaft_hz) + 2) + rng.uniform(0, 1)
        times = (turns + rng.uniform(0.0, 0.02) * rng.standard_normal(len(turns))) / m.shaft_hz
        out += _impacts(n, m.fs, times, rub_ms2 * rng.uniform(0.3, 1.0, len(times)),
                        rng.uniform(1000, min(8000, 0.4 * m.fs)), rng)
    if m.impulse_rate_hz > 0 and m.impulse_amplitude > 0:  # Poisson times: periodic at no order
        k = rng.poisson(m.impulse_rate_hz * n / m.fs)
        times = np.sort(rng.uniform(0, n / m.fs, k))
        out += _impacts(n, m.fs, times, m.impulse_amplitude * rng.exponential(1.0, k),
                        rng.uniform(1000, min(10000, 0.4 * m.fs)), rng)
    return out


def _sines(n: int, fs: float, lines) -> np.ndarray:
    """sum of a sin(2 pi f i / fs + phase), i = 0..n-1, over ``lines`` of (f Hz, a, phase rad)."""
    if not lines:
        return np.zeros(n)
    # imported here: the client plans with sensors.py and compiles nothing
    from .sensor_kernels import sine_sum

    f, a, phase = (np.array(c, dtype=float) for c in zip(*lines))
    return sine_sum(n, 2 * np.pi * f / fs, a, phase)


def _impacts(n, fs, times, amps, fn, rng) -> np.ndarray:
    """Impacts at ``times`` (s) with peak ``amps`` ringing a damped resonance at ``fn`` Hz."""
    zeta = rng.uniform(0.02, 0.08)
    tr = np.arange(int(min(0.02, 8 / (zeta * 2 * np.pi * fn)) * fs)) / fs
    ring = np.exp(-zeta * 2 * np.pi * fn * tr) * np.sin(2 * np.pi * fn * tr)
    idx = (np.asarray(times) * fs).astype(int)
    keep = (idx >= 0) & (idx < n)
    out = np.zeros(n)
    # tens of impacts per record, each a ring of a few hundred samples: added where they fall
    # (an FFT convolution of the whole pulse train costs 10-20 times as much, for the same sum)
    for i, a in zip(idx[keep], np.asarray(amps)[keep]):
        m = min(len(ring), n - i)
        out[i:i + m] += a * ring[:m]
    return out


def _resonant_floor(noise: np.ndarray, fs: float, count: int, rng) -> np.ndarray:
    """The noise floor seen through ``count`` random structural resonances (1-10 kHz, Q 5-30),
    half of its power white, at the same RMS."""
    rms = noise.std()
    coloured = np.zeros_like(noise)
    for _ in range(count):
        fn = rng.uniform(1000, min(10000, 0.45 * fs))
        coloured += rng.uniform(0.3, 1.0) * _resonance(noise, fs, fn, rng.uniform(5, 30))
    coloured -= coloured.mean()
    out = np.sqrt(0.5) * noise / rms + np.sqrt(0.5) * coloured / (coloured.std() + 1e-30)
    return rms * out / out.std()


def _resonance(x, fs, fn, q):
    """Second-order accelerometer response: unity at low frequency, gain ~q at fn."""
    wn = 2 * np.pi * fn
    # the bilinear transform of wn^2 / (s^2 + wn/q s + wn^2), s = 2 fs (z - 1) / (z + 1), written out
    # (what scipy.signal.bilinear computes, without its general polynomial machinery per call)
    k = 2.0 * fs
    a0 = k * k + wn / q * k + wn * wn
    b = np.array([wn * wn, 2 * wn * wn, wn * wn]) / a0
    a = np.array([1.0, 2 * (wn * wn - k * k) / a0, (k * k - wn / q * k + wn * wn) / a0])
    # imported here: the client plans with sensors.py and compiles nothing
    from .sensor_kernels import biquad

    return biquad(b, a, np.ascontiguousarray(x, dtype=np.float64))


def _noise(n, fs, rms, pink_fraction, rng, floor_f_hz=(), floor_amplitude=()):
    """The broadband floor: ``n`` samples of Gaussian noise at ``rms`` (m/s^2), a
    ``pink_fraction`` of its power with a 1/f spectrum, the rest white; where the machine's floor
    is known (``floor_f_hz``, ``floor_amplitude``: its amplitude spectral density, interpolated
    linearly and held flat beyond the ends), seen through that shape, at the same RMS.

    A white floor is drawn in time. Any other is drawn once as a spectrum: independent complex
    Gaussian bins, which is what the FFT of white noise is, scaled by the square root of the
    power spectrum (the pink and white parts' powers add, as for independent noises), at the
    next fast FFT length and cut to n (a record of revolutions can have any length, and one with
    a large prime factor costs ten times as much). One draw and one inverse FFT: the floor had
    been two time-domain draws and three FFTs (2.0-2.2 against 1.0-1.1 ms for a 36 000-sample
    record, about a seventh of a corpus run's time outside the integrator; issue 15).
    """
    if rms == 0:
        return np.zeros(n)
    if pink_fraction == 0 and not floor_f_hz:
        white = rng.standard_normal(n)
        return rms * white / white.std()
    n_fft = fast_length(n)
    f = np.arange(n_fft // 2 + 1) * (fs / n_fft)  # Hz, the rfft bins
    bins = rng.standard_normal(2 * len(f)).view(np.complex128)  # real and imaginary parts
    bins[0] = 0.0  # no mean
    power = np.full(len(f), 1.0 - pink_fraction)
    if pink_fraction > 0:
        # 1/f, scaled so that the pink part holds exactly its fraction of this draw's power: its
        # few lowest bins carry a quarter of it and scatter, and they should move the pink part
        # alone, not the white level above them (as two separately normalised draws had it)
        pink = f[1] / np.maximum(f, f[1])
        drawn = bins.real ** 2 + bins.imag ** 2
        power += pink_fraction * pink * (drawn.sum() / (drawn @ pink))
    if floor_f_hz:
        power *= np.interp(f, np.asarray(floor_f_hz, float), np.asarray(floor_amplitude, float)) ** 2
    bins *= np.sqrt(power)
    # numpy's FFT, the same pocketfft as scipy.fft's (the same samples), without scipy.fft's 0.2 s import
    # in every worker's start (issue 15)
    x = np.fft.irfft(bins, n_fft)[:n]
    return rms * x / (x.std() + 1e-300)
