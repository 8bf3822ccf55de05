"""Compiled inner loops of the KCF tracker: the per-frame spectrum arithmetic.

Each runs over some 10^4 complex values per target, where numpy's chain of temporaries (a
conjugate, a product, a sum; or a scale, another scale, an add) costs several times the
arithmetic. Spectra are rfft2 halves: (..., C, T, T//2+1) complex64, T even.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, fastmath=True, nogil=True)
def cross_power(xf: np.ndarray, zf: np.ndarray) -> np.ndarray:
    """sum_c conj(x_f,c) z_f,c for (N, C, P) batches of flattened spectra: the spectrum of
    KCF eq. 31's x . z term. The inner loop runs over one channel's P contiguous values."""
    n, c, p = zf.shape
    out = np.zeros((n, p), np.complex64)
    for m in range(n):
        for ch in range(c):
            for q in range(p):
                out[m, q] += np.conj(xf[m, ch, q]) * zf[m, ch, q]
    return out


@numba.njit(cache=True, fastmath=True, nogil=True)
def blend_model(
    xf: np.ndarray,
    alphaf: np.ndarray,
    xf_new: np.ndarray,
    label_f: np.ndarray,
    kf: np.ndarray,
    lam: float,
    rate: float,
) -> float:
    """In place, KCF's model update: alpha_f <- (1-r) alpha_f + r y_f / (k_f^xx + lambda)
    (eq. 17) and x_f <- (1-r) x_f + r x_f,new. Returns |x|^2 of the blended x (Parseval: the half
    spectrum counts twice but for its zero and Nyquist columns)."""
    t, k = alphaf.shape
    keep, rate, lam = np.float32(1.0 - rate), np.float32(rate), np.float32(lam)  # stay complex64
    for i in range(t):
        for j in range(k):
            alphaf[i, j] = keep * alphaf[i, j] + rate * (label_f[i, j] / (kf[i, j] + lam))
    x, x_new = xf.reshape(-1, k), xf_new.reshape(-1, k)
    inner = np.float32(0.0)  # columns 1..k-2 (each stands for two of the full spectrum)
    edges = np.float32(0.0)  # the zero and Nyquist columns
    for r in range(x.shape[0]):
        for j in range(k):
            v = keep * x[r, j] + rate * x_new[r, j]
            x[r, j] = v
            inner += v.real * v.real + v.imag * v.imag
        edges += abs(x[r, 0]) ** 2 + abs(x[r, k - 1]) ** 2
    return (2.0 * inner - edges) / (t * t)
