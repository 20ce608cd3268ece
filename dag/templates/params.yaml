# Parameters read by the stages of pipelines.yaml (a stage reruns when a param it lists changes).
capture:
  seed: 1
  take_seconds: 60          # length of each simulated take
  video: rgbd               # rgbd: render and record RGB-D through depthai (~25 MB/min); none: audio + solver only
  faults:                   # rig faults, like a real rig's; `enabled: false` gives a perfect rig
    enabled: true
  # one item per simulated take: SUBSET/sim-NNN (F1-F4: female actor, lower face; M1-M2: male, full face)
  takes: [F1/sim-000, F1/sim-001, F2/sim-000, F2/sim-001, F3/sim-000, F3/sim-001,
          F4/sim-000, F4/sim-001, M1/sim-000, M1/sim-001, M2/sim-000, M2/sim-001]
import:
  clip_tolerance: 5.0       # values this far outside 0-100 are clipped (and counted); further is an error
  max_nan_fraction: 0.05    # rows with missing values are dropped up to this fraction of the file
  livelink_timecode_fps: 0  # frame rate of Live Link timecodes' FF field; 0 infers it
align:
  max_gap_frames: 3         # gaps up to this many frames are interpolated; longer ones are masked
  mouth_lead_s: 0.012       # mouth-opening rate leads speech-energy onsets by this much (see README)
  max_offset_s: 0.5         # largest residual A/V offset the mouth/energy check searches
  correct: true             # shift the audio by the residual when the check is confident
features:
  n_mfcc: 13                # 13 MFCCs + deltas + delta-deltas = the paper's 39
  deltas: 2
  n_mels: 40
split:
  seed: 0
  validation: 0.15
  test: 0.2
