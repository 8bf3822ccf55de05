"""The 1-D scale filter of DSST / fDSST (Danelljan et al., BMVC 2014 and TPAMI 2017).

Once translation is known, the target is sampled at S sizes around its current one, each sample
resized to the same patch and turned into a feature vector; a multi-channel correlation filter over
the scale axis then says which size fits best. This is much cheaper than running the translation
filter at several scales, and it resolves scale changes of a few per cent per frame.
"""

from __future__ import annotations

import numba
import numpy as np


class ScaleFilter:
    """One target's scale filter: learn from and evaluate (S, D) stacks of scale samples."""

    def __init__(self, n_scales: int, step: float, sigma_factor: float, lam: float) -> None:
        half = (n_scales - 1) / 2
        self.exponents = np.arange(n_scales) - half
        self.factors = step**self.exponents  # relative size of each sample
        self.step = step
        self.lam = lam
        # The real DFT over the S scales, Hann window folded in, as an (S, 2 (S//2+1)) matrix with
        # real and imaginary parts interleaved: one BLAS product transforms all D feature columns
        # at once (much faster than D tiny FFTs), and its (D, 2 (S//2+1)) float32 result is,
        # byte for byte, the (D, S//2+1) complex64 spectrum.
        window = np.hanning(n_scales + 2)[1:-1]
        k = np.arange(n_scales // 2 + 1)[:, None]
        dft = np.exp(-2j * np.pi * k * np.arange(n_scales)[None, :] / n_scales) * window
        interleaved = np.stack([dft.real, dft.imag], axis=-1).transpose(1, 0, 2)
        self._dft = np.ascontiguousarray(interleaved.reshape(n_scales, -1), np.float32)
        # Gaussian label over the scale axis, peak at the current size (DSST's sigma rule).
        sigma = sigma_factor * np.sqrt(n_scales)
        label = np.exp(-0.5 * (self.exponents / sigma) ** 2)
        self.label_f = np.fft.rfft(np.fft.ifftshift(label)).astype(np.complex64)
        # irfft then fftshift (the centre sample: no change) as two real matrices acting on the
        # real and imaginary parts of a spectrum; the DFT is linear, so column k is irfft(e_k).
        basis = np.eye(n_scales // 2 + 1)
        self._inverse_re = np.fft.fftshift(np.fft.irfft(basis, n=n_scales, axis=0), axes=0)
        self._inverse_im = np.fft.fftshift(np.fft.irfft(1j * basis, n=n_scales, axis=0), axes=0)
        self.num_conj: np.ndarray | None = None
        self.den: np.ndarray | None = None

    def spectrum(self, samples: np.ndarray) -> np.ndarray:
        """Windowed rfft of (S, D) samples along the scale axis: (S//2+1, D) complex."""
        product = samples.T @ self._dft
        return product.view(np.complex64).T

    def learn(self, spectrum: np.ndarray, rate: float) -> None:
        """Blend in the filter of these samples (DSST eq. 5); `rate` 1 replaces the model.

        A = conj(G) F per feature dimension, B = sum_d |F_d|^2; A is kept conjugated, as eq. 6
        uses it, and blended in place.
        """
        if self.num_conj is None or self.den is None or rate >= 1.0:
            self.num_conj = np.zeros(spectrum.shape, np.complex64, order="F")
            self.den = np.zeros(spectrum.shape[0], np.float32)
            rate = 1.0
        _blend(self.num_conj, self.den, self.label_f, spectrum, np.float32(rate))

    def estimate(self, spectrum: np.ndarray) -> float:
        """Best relative size change: argmax of y = F^-1(sum_d conj(A_d) Z_d / (B + lam)) (eq. 6).

        Sub-sample refined by a parabola through the peak and its neighbours.
        """
        if self.num_conj is None or self.den is None:
            raise RuntimeError("the scale filter has not learnt a model yet")
        resp_f = _correlate(self.num_conj, spectrum) / (self.den + self.lam)
        response = self._inverse_re @ resp_f.real + self._inverse_im @ resp_f.imag
        i = int(np.argmax(response))
        offset = 0.0
        if 0 < i < len(response) - 1:
            left, mid, right = response[i - 1], response[i], response[i + 1]
            curvature = left - 2 * mid + right
            if curvature < 0:
                offset = 0.5 * (left - right) / curvature
        return float(self.step ** (self.exponents[i] + offset))


# The per-frame scale filter arithmetic runs over some S/2 x 1,000 values per target; one compiled
# pass each beats numpy's chain of complex temporaries several times over. The arrays are (S/2, D)
# in Fortran order (the transposed view `spectrum` returns), so the inner loops run over the
# frequencies, contiguous in memory.


@numba.njit(cache=True, fastmath=True, nogil=True)
def _correlate(num_conj: np.ndarray, spectrum: np.ndarray) -> np.ndarray:
    """sum_d conj(A_d) Z_d per frequency: the numerator of DSST eq. 6."""
    s, d = spectrum.shape
    out = np.zeros(s, np.complex64)
    for j in range(d):
        for i in range(s):
            out[i] += num_conj[i, j] * spectrum[i, j]
    return out


@numba.njit(cache=True, fastmath=True, nogil=True)
def _blend(
    num_conj: np.ndarray, den: np.ndarray, label_f: np.ndarray, spectrum: np.ndarray, rate: float
) -> None:
    """In place, DSST eq. 5: conj(A) <- (1-r) conj(A) + r G conj(F), B <- (1-r) B + r |F|^2."""
    s, d = spectrum.shape
    keep = np.float32(1.0) - rate
    energy = np.zeros(s, np.float32)
    for j in range(d):
        for i in range(s):
            z = spectrum[i, j]
            num_conj[i, j] = keep * num_conj[i, j] + rate * (label_f[i] * np.conj(z))
            energy[i] += z.real * z.real + z.imag * z.imag
    for i in range(s):
        den[i] = keep * den[i] + rate * energy[i]
