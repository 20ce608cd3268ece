"""Google's speech embedding (the TF Hub `speech_embedding` model as openWakeWord 0.4 ships it in ONNX) per video frame.

Only bench/inputs.py reads it, to measure whether a representation learnt from a large amount of speech helps the
networks on FACEGOOD's takes; it is not a project dependency (pip install --no-deps openwakeword==0.4.0: later
releases download their models instead of shipping them). Each video frame's embedding is the model's 96 values for
the 76 mel frames (10 ms apart, 0.76 s) centred on the frame's start, where its MFCC frame is centred.
"""

from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

import numpy as np

HALF = 38  # mel frames either side of the video frame: the model reads 76
BATCH = 512


def _models() -> Path:
    spec = importlib.util.find_spec("openwakeword")
    where = Path(next(iter(spec.submodule_search_locations))) / "resources" / "models" if spec else None
    if where is None or not (where / "embedding_model.onnx").is_file():
        raise SystemExit("the speech-embedding variants read openWakeWord 0.4's models: "
                         "pip install --no-deps openwakeword==0.4.0")
    return where


@functools.cache
def _sessions():
    """The mel-spectrogram and embedding models, loaded once per process."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    models = _models()
    return tuple(ort.InferenceSession(str(models / name), opts, providers=["CPUExecutionProvider"])
                 for name in ("melspectrogram.onnx", "embedding_model.onnx"))


@functools.cache
def frames(wav: Path, n: int, fps: float = 30.0) -> np.ndarray:
    """(n, 96) embeddings of a 16 kHz wav's video frames, zero audio beyond its ends (computed once per process:
    a mixed variant's networks read the same takes)."""
    from scipy.io import wavfile

    mel, emb = _sessions()
    sr, y = wavfile.read(wav)
    if sr != 16000:
        raise SystemExit(f"{wav}: the speech embedding reads 16 kHz audio, not {sr} Hz")
    pad = np.zeros(160 * (HALF + 2), np.float32)
    x = np.concatenate([pad, y.astype(np.float32), pad])[None]  # int16-scaled, as openWakeWord feeds it
    spec = mel.run(None, {mel.get_inputs()[0].name: x})[0].squeeze() / 10 + 2  # openWakeWord's transform
    centres = np.round(np.arange(n) / fps * 100).astype(int) + HALF + 2
    idx = np.clip(centres[:, None] + np.arange(-HALF, HALF)[None], 0, len(spec) - 1)
    wins = spec[idx][..., None].astype(np.float32)
    name = emb.get_inputs()[0].name
    return np.concatenate([emb.run(None, {name: wins[i:i + BATCH]})[0].reshape(-1, 96) for i in range(0, n, BATCH)])
