"""Reading audio: header checked first, decoded block by block (mono early), bounded by what the take allows."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from capture import wav
from dataset.audio import read_mono
from tests import bombs as B


def test_mono_is_mixed_block_by_block_not_after_decoding_every_channel(tmp_path):
    path = B.audio_long(tmp_path / "eight.wav", 60, 8, 48000, "WAV")
    tracemalloc.start()
    try:
        audio, rate = read_mono(path)  # as align, shard and infer read it
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert audio.shape == (60 * 48000,) and rate == 48000
    assert peak < 2 * audio.nbytes  # all eight channels at once would be 8x, plus the mix
    every, _ = wav.read(path)
    assert np.array_equal(audio, every.mean(axis=1))  # the same mix as averaging them all at once


def test_audio_longer_than_its_take_allows_is_refused_from_the_header(tmp_path):
    path = B.audio_long(tmp_path / "long.flac", 300, 2, 8000)
    with pytest.raises(wav.AudioError, match=r"long\.flac: 300\.0 s of audio, longer than the 12\.0 s its take allows$"):
        read_mono(path, max_seconds=12.0)


def test_header_claiming_absurd_channels_is_refused(tmp_path):
    import soundfile as sf

    sf.write(tmp_path / "many.wav", np.zeros((100, 65), np.float32), 16000, subtype="PCM_16")
    with pytest.raises(wav.AudioError, match=r"many\.wav: its header declares 65 channels, more than 64$"):
        wav.read(tmp_path / "many.wav")


def test_flac_claiming_two_terabytes_is_one_line_not_an_allocation(tmp_path):
    path = B.flac_lying(tmp_path / "lie.flac")  # 19 kB whose STREAMINFO claims 2^36 frames x 8 channels
    with pytest.raises(wav.AudioError) as err:
        wav.read(path)
    assert str(err.value).startswith(f"{path}: ") and "\n" not in str(err.value)
