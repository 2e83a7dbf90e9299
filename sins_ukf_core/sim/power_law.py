"""Still-sensor rate noise with the IEEE Std 952 terms the simulated ADIS16354 has not: a flicker
(bias-instability) floor and a rate random walk, beside white noise.

:func:`power_law_rate_noise` returns ``n`` readings at ``rate_hz`` of the sum of

- white noise of density ``white`` (unit/sqrt(Hz)): per-reading std ``white sqrt(rate_hz)``
  (the convention of :mod:`sins_ukf_core.sim.imu`), Allan variance ``white^2 / tau``;
- flicker noise of bias instability ``flicker`` (unit): two-sided PSD ``B^2 / (2 pi f)``, shaped in
  the frequency domain over the record (numpy's unnormalised FFT: ``E|X_k|^2 = n fs S(f_k)``; the
  record's own length is the low-frequency cut-off), Allan deviation ``0.664 B`` flat where the
  sampling and the record's length do not bend it (a few samples and a tenth of the record away);
- a rate random walk of ``random_walk`` (unit/sqrt(s)): the running sum of
  ``random_walk / sqrt(rate_hz)`` white steps, Allan variance ``K^2 tau / 3``.

Used by test/test_allan.py and bench/allan_record_length.py to check the Allan fit on known terms.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["power_law_rate_noise"]


def power_law_rate_noise(rng: np.random.Generator, n: int, rate_hz: float, white: float, flicker: float,
                         random_walk: float) -> np.ndarray:
    """``n`` readings (n,) at ``rate_hz`` of white + flicker + random-walk rate noise (module
    docstring), drawn from ``rng`` in a fixed order (white, flicker, random walk)."""
    y = white * math.sqrt(rate_hz) * rng.standard_normal(n)
    f = np.fft.rfftfreq(n, 1.0 / rate_hz)
    psd = np.zeros_like(f)
    psd[1:] = flicker**2 / (2.0 * np.pi * f[1:])
    unit = rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)
    y += np.fft.irfft(np.sqrt(n * rate_hz * psd / 2.0) * unit, n)
    y += np.cumsum(random_walk / math.sqrt(rate_hz) * rng.standard_normal(n))
    return y
