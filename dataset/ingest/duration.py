"""An export's length against its audio's: the bound applied before an export is decoded, and the check after it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from capture import wav

from dataset.ingest.names import ImportError_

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
    """A take's audio length (from its header, nothing decoded), where it starts against the export, and how far
    the export may differ from it."""

    path: Path
    seconds: float
    gap_s: float
    gap: float
    start_s: float | None = None  # the audio's first sample on the export's clock; None: `offset_s` after its first frame
    offset_s: float = 0.0

    @classmethod
    def of(cls, audio: Path, gap_s: float, gap: float, start_s: float | None = None, offset_s: float = 0.0) -> AudioLength:
        """The header's length of `audio`; AudioError for an unreadable file."""
        return cls(audio, wav.header(audio).seconds, gap_s, gap, start_s, offset_s)

    def check(self, export: Path, export_s: float, what: str, first_s: float = 0.0) -> None:
        """ImportError_ naming the export and the audio when, once the audio is placed by its start, the export's
        frames without audio and the audio after the export's end together exceed the allowed gap (audio before the
        export's first frame, `first_s`, is pre-roll and counts for nothing)."""
        begin = (first_s + self.offset_s if self.start_s is None else self.start_s) - first_s  # on the export's span
        overlap = max(0.0, min(export_s, begin + self.seconds) - max(0.0, begin))
        apart = export_s - overlap + max(0.0, begin + self.seconds - export_s)
        allowed = max(self.gap_s, self.gap * min(export_s, self.seconds))
        if apart > allowed:
            placed = f" starting {begin:+.1f} s from its first frame" if abs(begin) >= 0.05 else ""
            raise ImportError_(f"{export}: {what} last {export_s:.1f} s, its audio {self.path} {self.seconds:.1f} s"
                               f"{placed}: more than the {allowed:.1f} s apart that import.max_duration_gap_s and "
                               f"import.max_duration_gap allow ({apart:.1f} s)")

    def check_rows(self, export: Path, per_second: float) -> None:
        """ImportError_ when the export has more lines than `per_second` per second of the longest agreeing length."""
        limit = int(longest_partner(self.seconds, self.gap_s, self.gap) * per_second) + 2  # the header, a last frame
        if count_lines(export, limit) > limit:
            raise ImportError_(f"{export}: over {limit} lines, more than {per_second:g} rows per second of its audio "
                               f"{self.path} ({self.seconds:.1f} s, within import.max_duration_gap_s and "
                               f"import.max_duration_gap) allow")
