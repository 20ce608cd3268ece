"""An export's length against its audio's: the bound applied before an export is decoded, and the check after it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from capture import wav

from .names import ImportError_

_BLOCK = 1 << 20


def longest_partner(seconds: float, gap_s: float, gap: float) -> float:
    """The longest length that still agrees with `seconds`: more than `gap_s`, or `gap` of it, apart is refused."""
    return seconds + max(gap_s, gap * seconds)


def count_lines(path: Path, limit: int) -> int:
    """Newlines in `path`, counted block by block, stopping once over `limit`."""
    lines = 0
    with open(path, "rb") as fh:
        while lines <= limit and (block := fh.read(_BLOCK)):
            lines += block.count(b"\n")
    return lines


@dataclass(frozen=True)
class AudioLength:
    """A take's audio length (from its header, nothing decoded) and how far an export may differ from it."""

    path: Path
    seconds: float
    gap_s: float
    gap: float

    @classmethod
    def of(cls, audio: Path, gap_s: float, gap: float) -> AudioLength:
        """The header's length of `audio`; AudioError for an unreadable file."""
        return cls(audio, wav.header(audio).seconds, gap_s, gap)

    def check(self, export: Path, export_s: float, what: str) -> None:
        """ImportError_ naming the export and the audio when their lengths are further apart than allowed."""
        allowed = max(self.gap_s, self.gap * min(export_s, self.seconds))
        if abs(export_s - self.seconds) > allowed:
            raise ImportError_(f"{export}: {what} last {export_s:.1f} s, its audio {self.path} {self.seconds:.1f} s: "
                               f"more than the {allowed:.1f} s apart that import.max_duration_gap_s and "
                               f"import.max_duration_gap allow")

    def check_rows(self, export: Path, per_second: float) -> None:
        """ImportError_ when the export has more lines than `per_second` per second of the longest agreeing length."""
        limit = int(longest_partner(self.seconds, self.gap_s, self.gap) * per_second) + 2  # the header, a last frame
        if count_lines(export, limit) > limit:
            raise ImportError_(f"{export}: over {limit} lines, more than {per_second:g} rows per second of its audio "
                               f"{self.path} ({self.seconds:.1f} s, within import.max_duration_gap_s and "
                               f"import.max_duration_gap) allow")
