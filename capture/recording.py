"""Recordings that are the same bytes for the same frames: depthai's recorders stamp every MCAP record with the
host's wall clock at the moment it was written (`log_time`), so two recordings of the same frames differ. A
recording made from known frames (the simulator, a replay, a recovery) is rewritten with each record stamped
by its position in the stream (frame i at i / fps seconds) instead. The frames, sequence numbers and capture
timestamps inside the messages are untouched; live recordings keep depthai's stamps."""

from __future__ import annotations

import contextlib
from pathlib import Path

from dag import durable

LZ4_LEVEL = 3  # depth chunks: level 0 doubles depthai's size, 3 is 1.3x at 0.05 s per 6 s take, 9 matches it at 0.3 s


class _Lz4:
    """Stands for the lz4 module inside mcap's writer, which calls lz4.frame.compress(data) at the fastest level."""

    class frame:  # noqa: N801 - the attribute path the writer uses
        @staticmethod
        def compress(data: bytes) -> bytes:
            import lz4.frame

            return lz4.frame.compress(data, compression_level=LZ4_LEVEL)


@contextlib.contextmanager
def _harder_lz4():
    import mcap.writer

    saved = mcap.writer.lz4
    mcap.writer.lz4 = _Lz4
    try:
        yield
    finally:
        mcap.writer.lz4 = saved


def settle_recordings(folder: Path, fps: float, names: tuple[str, ...]) -> None:
    """Settle each of the MCAP files `names` present in `folder`."""
    for name in names:
        if (folder / name).is_file():
            settle_mcap(folder / name, fps)


def settle_mcap(path: Path, fps: float) -> int:
    """Rewrite one MCAP file with position-based record times (LZ4 chunks, as depthai writes); returns records."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    with open(path, "rb") as src, _harder_lz4():
        reader = make_reader(src)
        header = reader.get_header()
        summary = reader.get_summary()
        with durable.replacing(path) as tmp, open(tmp, "wb") as dst:
            writer = Writer(dst, compression=CompressionType.LZ4)
            writer.start(profile=header.profile, library=header.library)
            schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
            channel_ids = {cid: writer.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0),
                                                        dict(c.metadata)) for cid, c in summary.channels.items()}
            count: dict[int, int] = {}
            n = 0
            for _, channel, message in reader.iter_messages(log_time_order=False):
                i = count.get(channel.id, 0)
                count[channel.id] = i + 1
                stamp = round(i * 1e9 / fps)
                writer.add_message(channel_ids[channel.id], stamp, message.data, stamp, message.sequence)
                n += 1
            writer.finish()
    return n
