"""Live capture from an OAK camera (depthai v3) with host audio on the same clock; kept thin.

Everything behind the sources — the stream checker, its journal, the recorders, session.json — is
shared with replay, which the tests exercise; only the sources here need a device.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from . import journal as J
from . import rig, wav
from .session import AudioInfo, Counts, Session

AUDIO_RATE = 48000
RGB_SIZE, DEPTH_SIZE = (320, 240), (160, 120)


def _audio_stream(folder: Path, clock, rate: int = AUDIO_RATE, open_stream=None):
    """An input stream writing audio.wav and audio_clock.csv block by block: sounddevice's, or `open_stream` called
    as sounddevice.InputStream is (a file-backed source in the tests, capture/file_audio.py)."""
    if open_stream is None:
        try:
            import sounddevice as sd
        except (ImportError, OSError) as exc:
            raise RuntimeError(f"host audio needs the sounddevice package and PortAudio (apt install libportaudio2): {exc}") from None
        open_stream = sd.InputStream
    out = wav.GrowingWav(folder / "audio.wav", rate)
    stamps = open(folder / "audio_clock.csv", "w", buffering=1, encoding="utf-8")
    stamps.write("sample,time\n")
    state = {"xruns": 0, "first": None}

    def callback(indata, frames, time_info, status):
        now = clock()  # capture-clock time as the block is handed over
        start = now - frames / rate - stream.latency  # when its first sample hit the ADC
        if status.input_overflow:
            state["xruns"] += 1
        if state["first"] is None:
            state["first"] = start
        stamps.write(f"{out.samples},{start:.6f}\n")
        out.append((indata[:, 0] * 32767).astype(np.int16))

    stream = open_stream(samplerate=rate, channels=1, dtype="float32", callback=callback)
    return stream, out, stamps, state


def capture_live(folder: Path, device_info, seconds: float, subset: str, actor: str, take: str | None = None,
                 fps: float = 30.0, script: str = "", face_region: str = "full") -> Session:
    """Record `seconds` of RGB, aligned depth and host audio into `folder`, crash-safe like replay; the take has no
    solver export yet (attach one with `a2f attach-solver`)."""
    import depthai as dai

    try:  # fail before anything is written when host audio cannot work
        import sounddevice  # noqa: F401
    except (ImportError, OSError) as exc:
        raise RuntimeError(f"host audio needs the sounddevice package and PortAudio (apt install libportaudio2): {exc}") from None

    def clock() -> float:
        return dai.Clock.now().total_seconds()

    session = Session(take_id=take or folder.name, subset=subset, actor_id=actor, script=script,
                      face_region=face_region, fps=fps,
                      camera={"model": device_info.name, "serial": device_info.getDeviceId()},
                      audio=AudioInfo("audio.wav", AUDIO_RATE, 1, 0.0, 0), source="capture", state="recording",
                      video={"rgb": rig.RGB_VIDEO, "rgb_meta": rig.RGB_META, "depth": rig.DEPTH_FILE})
    session.write(folder)
    journal = J.Journal(folder)
    with dai.Pipeline(dai.Device(device_info)) as pipeline:
        cam = pipeline.create(dai.node.Camera).build(dai.CameraBoardSocket.CAM_A)
        rgb = cam.requestOutput(RGB_SIZE, dai.ImgFrame.Type.BGR888i, fps=fps)
        left = pipeline.create(dai.node.Camera).build(dai.CameraBoardSocket.CAM_B)
        right = pipeline.create(dai.node.Camera).build(dai.CameraBoardSocket.CAM_C)
        stereo = pipeline.create(dai.node.StereoDepth)
        left.requestOutput((640, 400), fps=fps).link(stereo.left)
        right.requestOutput((640, 400), fps=fps).link(stereo.right)
        stereo.setDepthAlign(dai.CameraBoardSocket.CAM_A)
        stereo.setOutputSize(*DEPTH_SIZE)
        checker = pipeline.create(rig.make_checker_class())
        checker.journal = journal
        rgb.link(checker.rgb_in)
        stereo.depth.link(checker.depth_in)
        rig._recorders(pipeline, checker, folder, fps)
        stream, audio, stamps, state = _audio_stream(folder, clock)
        calib = pipeline.getDefaultDevice().readCalibration()
        session.calibration = {"rgb_intrinsics": calib.getCameraIntrinsics(dai.CameraBoardSocket.CAM_A, *RGB_SIZE)}
        pipeline.start()
        stream.start()
        end = time.monotonic() + seconds
        while pipeline.isRunning() and time.monotonic() < end:
            time.sleep(0.05)
        stream.stop()
        pipeline.stop()
    audio.close()
    stamps.close()
    st = checker.stats["rgb"]
    session.audio.first_sample_time = round(state["first"] or 0.0, 6)
    session.counts = Counts(frames=st.frames, dropped_frames=st.dropped, audio_xruns=state["xruns"])
    session.capture_start = round(st.first_ts or 0.0, 6)
    session.capture_end = round((st.last_ts or 0.0) + 1 / fps, 6)
    session.state = "complete"
    session.write(folder)
    journal.discard()
    return session
