"""Real speech with phoneme timings from eSpeak NG (the library and voices shipped by espeakng-loader)."""

from __future__ import annotations

import ctypes
import threading
import zlib
from dataclasses import dataclass

import numpy as np

AUDIO_OUTPUT_SYNCHRONOUS = 2
INIT_PHONEME_EVENTS = 0x0001
INIT_DONT_EXIT = 0x8000
EVENT_WORD, EVENT_SENTENCE, EVENT_END, EVENT_PHONEME = 1, 2, 5, 7
PARAM_RATE, PARAM_VOLUME, PARAM_PITCH, PARAM_RANGE = 1, 2, 3, 4
CHARS_UTF8 = 1


class _EventId(ctypes.Union):
    _fields_ = [("number", ctypes.c_int), ("name", ctypes.c_char_p), ("string", ctypes.c_char * 8)]


class _Event(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("unique_identifier", ctypes.c_uint), ("text_position", ctypes.c_int),
                ("length", ctypes.c_int), ("audio_position", ctypes.c_int), ("sample", ctypes.c_int),
                ("user_data", ctypes.c_void_p), ("id", _EventId)]


_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int, ctypes.POINTER(_Event))


@dataclass(frozen=True)
class Phoneme:
    """One phoneme event: eSpeak's mnemonic and its start sample in the synthesised audio."""

    name: str
    sample: int


@dataclass(frozen=True)
class Utterance:
    """Synthesised speech: int16 mono samples, their rate, and phoneme onsets."""

    audio: np.ndarray
    rate: int
    phonemes: tuple[Phoneme, ...]
    words: tuple[int, ...]  # start sample of each word


@dataclass(frozen=True)
class Voice:
    """An eSpeak voice with prosody settings."""

    name: str = "en-us+f3"
    rate_wpm: int = 160
    pitch: int = 50  # 0-100
    pitch_range: int = 50  # 0-100


class Espeak:
    """Process-wide eSpeak NG engine (the library is not re-entrant), in synchronous mode."""

    _lock = threading.Lock()
    _lib = None
    _libc = None
    _rate = 0

    def __init__(self) -> None:
        with Espeak._lock:
            if Espeak._lib is None:
                Espeak._load()

    @staticmethod
    def _load() -> None:
        import espeakng_loader

        lib = ctypes.CDLL(espeakng_loader.get_library_path())
        lib.espeak_Initialize.restype = ctypes.c_int
        lib.espeak_Initialize.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_char_p, ctypes.c_int]
        rate = lib.espeak_Initialize(AUDIO_OUTPUT_SYNCHRONOUS, 0, espeakng_loader.get_data_path().encode(),
                                     INIT_PHONEME_EVENTS | INIT_DONT_EXIT)
        if rate <= 0:
            raise RuntimeError("eSpeak NG failed to initialise (voice data missing?)")
        lib.espeak_SetVoiceByName.argtypes = [ctypes.c_char_p]
        lib.espeak_SetParameter.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int]
        lib.espeak_Synth.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_uint, ctypes.c_int,
                                     ctypes.c_uint, ctypes.c_uint, ctypes.POINTER(ctypes.c_uint), ctypes.c_void_p]
        lib.espeak_SetSynthCallback.argtypes = [_CALLBACK]
        Espeak._lib, Espeak._rate = lib, rate
        lib.espeak_ng_SetRandSeed.argtypes = [ctypes.c_long]
        Espeak._libc = ctypes.CDLL(None)

    def reset(self) -> None:
        """Reload the library so its hidden state (voice flutter phase) starts afresh: same calls, same audio."""
        import _ctypes

        with Espeak._lock:
            if Espeak._lib is not None:
                Espeak._lib.espeak_Terminate()
                _ctypes.dlclose(Espeak._lib._handle)
                Espeak._lib = None
            Espeak._load()

    @property
    def rate(self) -> int:
        """Output sample rate of the engine (22,050 Hz for eSpeak NG)."""
        return Espeak._rate

    def synth(self, text: str, voice: Voice) -> Utterance:
        """Speak `text` with `voice`; returns audio and phoneme onsets."""
        chunks: list[np.ndarray] = []
        events: list[tuple[int, int, str]] = []
        total = [0]

        def on_audio(wav, n, ev):
            i = 0
            while ev[i].type != 0:
                e = ev[i]
                if e.type == EVENT_PHONEME:
                    events.append((EVENT_PHONEME, e.audio_position, bytes(e.id.string).split(b"\0")[0].decode("utf-8", "replace")))
                elif e.type == EVENT_WORD:
                    events.append((EVENT_WORD, e.audio_position, ""))
                i += 1
            if n > 0 and wav:
                chunks.append(np.ctypeslib.as_array(wav, shape=(n,)).copy())
                total[0] += n
            return 0

        cb = _CALLBACK(on_audio)
        with Espeak._lock:
            lib = Espeak._lib
            lib.espeak_SetSynthCallback(cb)
            if lib.espeak_SetVoiceByName(voice.name.encode()) != 0:
                raise ValueError(f"eSpeak voice '{voice.name}' not found")
            lib.espeak_SetParameter(PARAM_RATE, int(voice.rate_wpm), 0)
            lib.espeak_SetParameter(PARAM_PITCH, int(voice.pitch), 0)
            lib.espeak_SetParameter(PARAM_RANGE, int(voice.pitch_range), 0)
            data = text.encode("utf-8") + b"\0"
            # eSpeak seeds its noise generator from the wall clock (time(NULL)) and also calls libc's rand():
            # seed both from what is spoken, so an utterance is the same bytes in any process, order and second
            seed = zlib.crc32(data + voice.name.encode())
            lib.espeak_ng_SetRandSeed(seed)
            Espeak._libc.srand(seed)
            buf = ctypes.create_string_buffer(data)
            lib.espeak_Synth(buf, len(data), 0, 0, 0, CHARS_UTF8, None, None)
            lib.espeak_Synchronize()
        audio = np.concatenate(chunks) if chunks else np.zeros(0, np.int16)
        ms = self.rate / 1000.0
        phonemes = tuple(Phoneme(name, int(round(pos * ms))) for kind, pos, name in events if kind == EVENT_PHONEME and name)
        words = tuple(int(round(pos * ms)) for kind, pos, _ in events if kind == EVENT_WORD)
        return Utterance(audio.astype(np.int16), self.rate, phonemes, words)
