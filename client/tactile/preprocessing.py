"""Signal preprocessing shared by training and inference (pure NumPy).

- `Preprocessing`: the event detectors' pipeline (D4.4 steps a-f, and 4.5's filter and
  decimation): centre the signal, cut a window around the peak, low-pass, decimate, centre,
  scale. Its fields are part of a model (section 4.6) and saved with it.
- `spectra`: the slip detector's input (4.7), the log power spectrum of 200-sample windows
  every 100 samples.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

SPECTRUM_WINDOW = 200
SPECTRUM_HOP = 100
SPECTRUM_BINS = SPECTRUM_WINDOW // 2 + 1     # 0..5 kHz in 50 Hz steps at 10 kHz


class ModelError(ValueError):
    """A model file or parameter set that cannot be used (the message says why)."""


@dataclass(frozen=True)
class Preprocessing:
    """Section 4.4/4.5's pipeline: centre, window at the peak, low-pass, decimate, centre, scale.

    `window` samples around the maximum of |x - mean(x)| (zero-padded at the edges); when
    `peak_high_hz` > 0 the maximum is taken on the signal band-passed to [`peak_low_hz`,
    `peak_high_hz`] (a `peak_taps`-coefficient linear-phase FIR), so that a louder event outside
    the band (a knock) does not take the window, which still cuts the unfiltered signal; when
    `lowpass_hz` > 0, a linear-phase FIR low-pass (`taps` coefficients, Hamming-windowed sinc)
    evaluated only at every `decimation`-th sample; then the window's mean is removed and the
    result divided by `scale` (LSB), or, when `normalise_lsb` > 0, by its own largest absolute
    value but at least `normalise_lsb` (the network then sees the event's shape, not its
    loudness, and noise below that floor stays small).

    With `candidates` K > 1 the K highest peaks at least `window` samples apart are each
    windowed: the input is (B, K, length), a bag of which one window holding the event is
    enough (a click beside a louder knock in the same band). The model scores each window and
    keeps the best (`model.EventModel.probabilities`). `detrend` > 0 removes from each window its
    least-squares polynomial of that degree (a baseline drift slower than the window).
    """

    window: int = 40
    lowpass_hz: float = 0.0
    decimation: int = 1
    scale: float = 50.0
    rate_hz: float = 10_000.0
    taps: int = 401
    peak_low_hz: float = 0.0
    peak_high_hz: float = 0.0
    peak_taps: int = 63
    candidates: int = 1
    normalise_lsb: float = 0.0
    detrend: int = 0

    def __post_init__(self) -> None:
        if self.window < 2 or self.decimation < 1 or self.window % self.decimation:
            raise ModelError(f"window {self.window} must be >= 2 and a multiple of decimation {self.decimation}")
        if self.lowpass_hz < 0 or self.lowpass_hz >= self.rate_hz / 2 or self.scale <= 0 or self.taps % 2 == 0:
            raise ModelError("lowpass_hz must be in [0, rate/2), scale > 0 and taps odd")
        if self.peak_high_hz and not (0 <= self.peak_low_hz < self.peak_high_hz < self.rate_hz / 2
                                      and self.peak_taps % 2):
            raise ModelError("the peak band must satisfy 0 <= peak_low_hz < peak_high_hz < rate/2, with peak_taps odd")
        if self.candidates < 1 or self.normalise_lsb < 0 or not 0 <= self.detrend <= 3:
            raise ModelError("candidates must be >= 1, normalise_lsb >= 0 and detrend in 0..3")

    @property
    def length(self) -> int:
        """Samples the network sees."""
        return self.window // self.decimation

    @cached_property
    def fir(self) -> np.ndarray:
        return _lowpass(self.lowpass_hz / self.rate_hz, self.taps)

    @cached_property
    def peak_fir(self) -> np.ndarray:
        """The band-pass the peak is located on: the difference of two low-passes."""
        high = _lowpass(self.peak_high_hz / self.rate_hz, self.peak_taps)
        if self.peak_low_hz == 0:
            return high
        low = _lowpass(self.peak_low_hz / self.rate_hz, self.peak_taps)
        return high - low

    @cached_property
    def _polyphase(self) -> np.ndarray:
        """The low-pass's reversed coefficients in rows of `decimation`, zero-padded: (phases, decimation)."""
        phases = -(-self.taps // self.decimation)
        coefficients = np.zeros(phases * self.decimation)
        coefficients[: self.taps] = self.fir[::-1]
        return coefficients.reshape(phases, self.decimation)

    @cached_property
    def _trend(self) -> tuple[np.ndarray, np.ndarray]:
        """The detrend polynomial's basis over a window (length, degree + 1) and its least-squares solver."""
        basis = np.vander(np.linspace(-1.0, 1.0, self.length), self.detrend + 1)
        return basis, np.linalg.pinv(basis)

    def _lowpassed(self, region: np.ndarray) -> np.ndarray:
        """The low-pass FIR evaluated at every `decimation`-th sample of each region row: output j
        is sum_t region[j d + t] h[taps - 1 - t]. In polyphase form: the row cut in blocks of d
        samples, one matrix product with the coefficients' rows, then a sum along the diagonals
        (no (rows, window, taps) copy of the samples, which cost as much as the rest together)."""
        phases, d = self._polyphase.shape
        blocks = self.length + phases - 1
        if region.shape[1] < blocks * d:
            region = np.pad(region, ((0, 0), (0, blocks * d - region.shape[1])))
        mixed = region[:, : blocks * d].reshape(len(region), blocks, d) @ self._polyphase.T
        return sum(mixed[:, q:q + self.length, q] for q in range(phases))

    def peaks(self, x: np.ndarray) -> np.ndarray:
        """The samples each centred signal of (B, n) is windowed around: (B,), or (B, K) with
        `candidates` K > 1 (the K highest at least `window` apart, highest first)."""
        if self.peak_high_hz:
            # the full linear convolution by FFT (cheaper than direct here); the filter's linear
            # phase delays it by taps // 2 samples, cut off to align it with the input
            taps, n = len(self.peak_fir), x.shape[1]
            size = _fast_length(n + taps - 1)
            full = np.fft.irfft(np.fft.rfft(x, size, axis=1) * _peak_spectrum(self, size), size, axis=1)
            x = full[:, taps // 2: taps // 2 + n]
        level = np.abs(x)
        if self.candidates == 1:
            return level.argmax(axis=1)
        found = np.empty((len(x), self.candidates), np.int64)
        samples = np.arange(x.shape[1])[None, :]
        for k in range(self.candidates):
            found[:, k] = level.argmax(axis=1)
            level = np.where(np.abs(samples - found[:, k:k + 1]) < self.window, -1.0, level)
        return found

    def __call__(self, signal: np.ndarray) -> np.ndarray:
        """One signal (n,) or a batch (B, n) to network input (B, length), or (B, K, length)
        with K `candidates`; float32."""
        x = np.atleast_2d(np.asarray(signal, dtype=np.float64))
        if x.shape[1] == 0:
            raise ModelError("cannot detect on an empty signal")
        x = x - x.mean(axis=1, keepdims=True)
        peak = self.peaks(x).reshape(len(x), -1)
        half = self.window // 2
        reach = self.taps // 2 if self.lowpass_hz > 0 else 0
        span = self.window + 2 * reach
        # only the stretch around each peak is cut out (zero-padded where it leaves the signal)
        starts = peak - half - reach
        region = np.zeros((len(x) * peak.shape[1], span))
        for row, (i, start) in enumerate((i, int(s)) for i in range(len(x)) for s in starts[i]):
            a, b = max(start, 0), min(start + span, x.shape[1])
            region[row, a - start:b - start] = x[i, a:b]
        out = self._lowpassed(region) if self.lowpass_hz > 0 else region[:, :: self.decimation]
        out = out - out.mean(axis=1, keepdims=True)
        if self.detrend:
            # a slow baseline drift over the window goes with its least-squares polynomial
            basis, solve = self._trend
            out = out - (out @ solve.T) @ basis.T
        if self.normalise_lsb:
            out = out / np.maximum(np.abs(out).max(axis=1, keepdims=True), self.normalise_lsb)
        else:
            out = out / self.scale
        out = out.astype(np.float32)
        return out.reshape(len(x), self.candidates, -1) if self.candidates > 1 else out


@lru_cache(maxsize=64)
def _peak_spectrum(preprocessing: Preprocessing, size: int) -> np.ndarray:
    """The peak band-pass's spectrum for an FFT of `size` (segments of one length recur)."""
    return np.fft.rfft(preprocessing.peak_fir, size)


def _fast_length(n: int) -> int:
    """The smallest 2^a 3^b 5^c >= n: an FFT of a length with a large prime factor is ~10x slower."""
    best = 1 << max(n - 1, 0).bit_length()
    fives = 1
    while fives < best:
        threes = fives
        while threes < best:
            length = threes << max(0, (n - 1) // threes).bit_length()   # threes * 2^k >= n
            best = min(best, length)
            threes *= 3
        fives *= 5
    return best


def _lowpass(cutoff: float, taps: int) -> np.ndarray:
    """A Hamming-windowed sinc low-pass at `cutoff` (cycles per sample), unit gain at DC."""
    n = np.arange(taps) - (taps - 1) / 2
    h = 2 * cutoff * np.sinc(2 * cutoff * n) * np.hamming(taps)
    return h / h.sum()


def spectra(signal: np.ndarray) -> np.ndarray:
    """Log power spectra of the 200-sample windows ending every 100 samples: (steps, 101).

    Each window is mean-subtracted (not tapered: a taper would hide an onset at the window's
    newest edge, which is what a 10 ms decision must see); its power spectral density has 101 bins,
    0 to 5 kHz in 50 Hz steps at 10 kHz; the feature is log10(PSD + 1e-3). Step k covers
    samples [100 k, 100 k + 200) and is decided at sample 100 k + 200.
    """
    x = np.asarray(signal, dtype=np.float64)
    if x.shape[-1] < SPECTRUM_WINDOW:
        return np.zeros((0, SPECTRUM_BINS), np.float32)
    frames = sliding_window_view(x, SPECTRUM_WINDOW)[::SPECTRUM_HOP]
    frames = frames - frames.mean(axis=1, keepdims=True)
    power = np.abs(np.fft.rfft(frames, axis=1)) ** 2 / SPECTRUM_WINDOW
    return np.log10(power + 1e-3).astype(np.float32)
