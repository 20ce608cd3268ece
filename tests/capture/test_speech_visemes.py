"""Speech from eSpeak NG with phoneme timings, and visemes with coarticulation."""

from __future__ import annotations

import numpy as np

from capture import channels as C
from capture.sim.speech import Espeak, Voice
from capture.sim.visemes import Segment, coarticulate, viseme_of


def test_speech_has_audio_and_ordered_phonemes():
    utt = Espeak().synth("Peter picked a pepper.", Voice("en-us+m3"))
    assert len(utt.audio) / utt.rate > 0.8 and np.abs(utt.audio).max() > 1000
    samples = [p.sample for p in utt.phonemes]
    assert samples == sorted(samples) and len(samples) >= 10
    assert "p" in {p.name for p in utt.phonemes}


def test_female_and_male_voices_differ_in_pitch():
    from capture.sim.behaviour import pitch_track

    def median_f0(voice):
        utt = Espeak().synth("A long and even sentence about the weather.", voice)
        f0 = pitch_track(utt.audio, utt.rate, np.arange(0, len(utt.audio) / utt.rate, 1 / 30))
        return np.median(f0[f0 > 0])

    assert median_f0(Voice("en-us+f3", pitch=62)) > 1.3 * median_f0(Voice("en-us+m3", pitch=34))


def test_viseme_classes():
    assert viseme_of("p") == viseme_of("b") == viseme_of("m") == "PP"
    assert viseme_of("'aI") == "aa" and viseme_of("u:") == "U" and viseme_of("_:") == "sil"
    assert viseme_of("f") == "FF" and viseme_of("S") == "CH"


def test_bilabial_closes_the_lips_and_vowel_opens_the_jaw():
    lower = C.region_names("lower")
    segs = [Segment("_", 0.0, 0.3), Segment("m", 0.3, 0.4), Segment("'A:", 0.4, 0.7), Segment("_", 0.7, 1.2)]
    t = np.arange(0, 1.2, 1 / 30)
    curves = coarticulate(segs, t, lower, lead_s=0.0)
    lips, jaw = curves[:, lower.index("LipsTogether")], curves[:, lower.index("JawOpen")]
    assert lips[int(0.35 * 30)] > 60 and jaw[int(0.55 * 30)] > 45
    assert jaw[int(0.35 * 30)] < jaw[int(0.55 * 30)]


def test_articulation_leads_the_sound():
    lower = C.region_names("lower")
    segs = [Segment("_", 0.0, 0.5), Segment("'A:", 0.5, 0.8), Segment("_", 0.8, 1.5)]
    t = np.arange(0, 1.5, 1 / 300)
    early = coarticulate(segs, t, lower, lead_s=0.05)[:, lower.index("JawOpen")]
    late = coarticulate(segs, t, lower, lead_s=0.0)[:, lower.index("JawOpen")]
    assert abs((np.argmax(late) - np.argmax(early)) / 300 - 0.05) < 0.01
