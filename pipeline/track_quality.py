"""How good a track's correlation response is, against that track's own history.

A fixed PSR or peak threshold is wrong for most targets: a textured car at 30 fps keeps peaks near
1 and PSRs of 20, a walking person at 10 fps gives 0.4 and 6 on every ordinary frame. Each track
therefore keeps running means and spreads (exponentially weighted, Welford-style) of its peak
and PSR over the frames it was found in, and judges each new response by them:

    ratio_q = q / mean_q,   low_q = min(r * mean_q, mean_q - k * spread_q)   (q = peak, PSR)

A response is lost only when both the peak and the PSR fall under their `low`; the model learns
only from a response whose ratios both clear the learning share; a lost track takes back only a
response whose ratios both clear the re-acquiring share, i.e. one about as strong as the track's
usual response.

The confidence the track reports is another matter: it must say when the box is wrong, and a
running mean follows a track that has slid onto the background, so a ratio to it stays near 1
there. The peak against the track's first frames (its plain mean over them, then frozen) does
fall: on the development set its ROC AUC at telling IoU > 0.3 frames from worse ones is 0.81,
against 0.42 for the ratios to the running means.
"""

from __future__ import annotations

import math


class RunningStat:
    """Exponentially weighted mean and spread of one quantity; the first samples are averaged
    plainly (weight 1/n) until 1/n falls to `rate`."""

    def __init__(self, rate: float) -> None:
        self.rate = rate
        self.count = 0
        self.mean = math.nan
        self.var = 0.0

    def add(self, value: float) -> None:
        self.count += 1
        w = max(1.0 / self.count, self.rate)
        if self.count == 1:
            self.mean = value
            return
        delta = value - self.mean
        self.mean += w * delta
        self.var = (1 - w) * (self.var + w * delta * delta)  # West's weighted variance update

    @property
    def spread(self) -> float:
        return math.sqrt(self.var)

    def ratio(self, value: float) -> float:
        """value / mean (1 before any sample; 0 for a non-positive mean)."""
        if self.count == 0:
            return 1.0
        return value / self.mean if self.mean > 0 else 0.0

    def is_low(self, value: float, share: float, sigmas: float) -> bool:
        """Below both `share` of the mean and `sigmas` spreads under it."""
        if self.count == 0:
            return False
        return value < min(share * self.mean, self.mean - sigmas * self.spread)


class ResponseQuality:
    """A track's running statistics of its response peak and peak-to-sidelobe ratio."""

    def __init__(self, rate: float) -> None:
        self.peak = RunningStat(rate)
        self.psr = RunningStat(rate)
        self.first_frames = max(1, round(1.0 / rate))  # the plainly averaged start
        self.first_peak = math.nan  # mean peak over them: the reference of `confidence`

    def add(self, peak: float, psr: float) -> None:
        self.peak.add(peak)
        self.psr.add(psr)
        if self.peak.count <= self.first_frames:
            self.first_peak = self.peak.mean

    def collapsed(self, peak: float, psr: float, share: float, sigmas: float) -> bool:
        """Both the peak and the PSR far under the track's usual: the target is not there."""
        return self.peak.is_low(peak, share, sigmas) and self.psr.is_low(psr, share, sigmas)

    def ratios(self, peak: float, psr: float) -> tuple[float, float]:
        return self.peak.ratio(peak), self.psr.ratio(psr)

    def clears(self, peak: float, psr: float, share: float) -> bool:
        """Both ratios at or above `share`."""
        rp, rs = self.ratios(peak, psr)
        return rp >= share and rs >= share

    def strength(self, peak: float, psr: float) -> float:
        """0..1: the product of the two ratios to the running means, each capped at 1."""
        rp, rs = self.ratios(peak, psr)
        return min(max(rp, 0.0), 1.0) * min(max(rs, 0.0), 1.0)

    def confidence(self, peak: float) -> float:
        """0..1: the peak over the track's first frames' mean peak, capped at 1."""
        if not self.first_peak > 0:
            return 1.0
        return min(max(peak / self.first_peak, 0.0), 1.0)
