"""What one pass over a frame source delivered and what it had to leave out.

Every source (MCAP recording, video file, live stream) fills the same report, so a replay's
summary and the console say the same things about each.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from replay.mcap_info import CorruptChunk


@dataclass
class SourceReport:
    """What one pass over the recording delivered and what it had to leave out."""

    frames: int = 0
    undecodable: int = 0  # image messages whose pixels did not decode (skipped)
    out_of_order: int = 0  # messages later than the reorder window allows (dropped)
    frames_before_keyframe: int = 0  # video frames before the first keyframe (skipped)
    dropped: int = 0  # live frames dropped from a full queue (the newest are kept)
    stalls: int = 0  # times a live stream sent nothing for its stall time
    damage: str | None = None  # where reading stopped early, and why
    corrupt_chunks: list[CorruptChunk] = field(default_factory=list)  # skipped, reading went on
    notes: list[str] = field(default_factory=list)

    @property
    def frames_skipped(self) -> int:
        return self.undecodable + self.frames_before_keyframe

    def note(self, text: str) -> None:
        if text not in self.notes:
            self.notes.append(text)
