"""The 1-D scale filter of DSST / fDSST (Danelljan et al., BMVC 2014 and TPAMI 2017).

Once translation is known, the target is sampled at S sizes around its current one, each sample
resized to the same patch and turned into a feature vector; a multi-channel correlation filter over
the scale axis then says which size fits best. This is much cheaper than running the translation
filter at several scales, and it resolves scale changes of a few per cent per frame.
"""

from __future__ import annotations

import numpy as np


class ScaleFilter:
    """One target's scale filter: learn from and evaluate (S, D) stacks of scale samples."""

    def __init__(self, n_scales: int, step: float, sigma_factor: float, lam: float) -> None:
        half = (n_scales - 1) / 2
        self.exponents = np.arange(n_scales) - half
        self.factors = step**self.exponents  # relative size of each sample
        self.step = step
        self.lam = lam
        # The real DFT over the S scales, Hann window folded in, as a (S//2+1, S) matrix: one
        # BLAS product transforms all D feature columns at once, much faster than D tiny FFTs.
        window = np.hanning(n_scales + 2)[1:-1]
        k = np.arange(n_scales // 2 + 1)[:, None]
        dft = np.exp(-2j * np.pi * k * np.arange(n_scales)[None, :] / n_scales) * window
        self._dft_re = np.ascontiguousarray(dft.real, np.float32)
        self._dft_im = np.ascontiguousarray(dft.imag, np.float32)
        # Gaussian label over the scale axis, peak at the current size (DSST's sigma rule).
        sigma = sigma_factor * np.sqrt(n_scales)
        label = np.exp(-0.5 * (self.exponents / sigma) ** 2)
        self.label_f = np.fft.rfft(np.fft.ifftshift(label)).astype(np.complex64)[:, None]
        self.num_conj: np.ndarray | None = None
        self.den: np.ndarray | None = None

    def spectrum(self, samples: np.ndarray) -> np.ndarray:
        """Windowed rfft of (S, D) samples along the scale axis: (S//2+1, D) complex."""
        return (self._dft_re @ samples) + 1j * (self._dft_im @ samples)

    def learn(self, spectrum: np.ndarray, rate: float) -> None:
        """Blend in the filter of these samples (DSST eq. 5); `rate` 1 replaces the model.

        A = conj(G) F per feature dimension, B = sum_d |F_d|^2; A is kept conjugated, as eq. 6
        uses it, and blended in place.
        """
        num_conj = self.label_f * np.conj(spectrum)
        den = np.einsum("sd,sd->s", spectrum.real, spectrum.real) + np.einsum(
            "sd,sd->s", spectrum.imag, spectrum.imag
        )
        if self.num_conj is None or self.den is None or rate >= 1.0:
            self.num_conj, self.den = num_conj, den
        else:
            self.num_conj *= 1 - rate
            self.num_conj += rate * num_conj
            self.den = (1 - rate) * self.den + rate * den

    def estimate(self, spectrum: np.ndarray) -> float:
        """Best relative size change: argmax of y = F^-1(sum_d conj(A_d) Z_d / (B + lam)) (eq. 6).

        Sub-sample refined by a parabola through the peak and its neighbours.
        """
        if self.num_conj is None or self.den is None:
            raise RuntimeError("the scale filter has not learnt a model yet")
        resp_f = np.einsum("sd,sd->s", self.num_conj, spectrum) / (self.den + self.lam)
        response = np.fft.fftshift(np.fft.irfft(resp_f, n=len(self.factors)))  # centre: no change
        i = int(np.argmax(response))
        offset = 0.0
        if 0 < i < len(response) - 1:
            left, mid, right = response[i - 1], response[i], response[i + 1]
            curvature = left - 2 * mid + right
            if curvature < 0:
                offset = 0.5 * (left - right) / curvature
        return float(self.step ** (self.exponents[i] + offset))
