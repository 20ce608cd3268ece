# Parameters read by the stages of pipelines.yaml (a stage reruns when a param it lists changes).
catalog:
  # Who is in the data, on which rig, recording which part of the face. `a2f add-take` registers new subsets
  # (and rigs declared from a channel file) in catalog.yaml beside this file; declare them here to fix them.
  # Built-in rigs: faceshift51 (Faceshift's 51, 0-100) and arkit52 (ARKit's 52 in Live Link Face's order, 0-1).
  # A rig of your own: NAME: {channels: FILE or [names], mouth: [channels that open the mouth], regions: {CHANNEL: upper}, scale: 1}
  rigs: {}
  subsets:                  # the paper's data sets: F1-F4 (female actor, lower face), M1-M2 (male actor, whole face)
    F1: {actor: F, rig: faceshift51, face_region: lower}
    F2: {actor: F, rig: faceshift51, face_region: lower}
    F3: {actor: F, rig: faceshift51, face_region: lower}
    F4: {actor: F, rig: faceshift51, face_region: lower}
    M1: {actor: M, rig: faceshift51, face_region: full}
    M2: {actor: M, rig: faceshift51, face_region: full}
capture:
  seed: 1
  take_seconds: 45          # length of each simulated take
  video: rgbd               # rgbd: render and record RGB-D through depthai (~25 MB/min); none: audio + solver only
  faults:                   # rig faults, like a real rig's; `enabled: false` gives a perfect rig
    enabled: true
  # one item per simulated take: SUBSET/sim-NNN (F1-F4: female actor, lower face; M1-M2: male, full face)
  # 4 takes per F set and 8 per M set (the paper's M scripts are twice as long), so that every set has
  # train, validation and test takes
  takes: [F1/sim-000, F1/sim-001, F1/sim-002, F1/sim-003, F2/sim-000, F2/sim-001, F2/sim-002, F2/sim-003,
          F3/sim-000, F3/sim-001, F3/sim-002, F3/sim-003, F4/sim-000, F4/sim-001, F4/sim-002, F4/sim-003,
          M1/sim-000, M1/sim-001, M1/sim-002, M1/sim-003, M1/sim-004, M1/sim-005, M1/sim-006, M1/sim-007,
          M2/sim-000, M2/sim-001, M2/sim-002, M2/sim-003, M2/sim-004, M2/sim-005, M2/sim-006, M2/sim-007]
import:
  clip_tolerance: 5.0       # values this far outside 0-100 are clipped (and counted); further is an error
  max_nan_fraction: 0.05    # rows with missing values are dropped up to this fraction of the file
  livelink_timecode_fps: 0  # frame rate of Live Link timecodes' FF field; 0 infers it
  max_duration_gap_s: 5.0   # an export's length and its audio's may differ by this much, or by this fraction
  max_duration_gap: 0.1     # of the shorter, whichever is larger; further apart is refused before decoding (docs/howto/daily-takes.md)
align:
  max_gap_frames: 3         # gaps up to this many frames are interpolated; longer ones are masked
  mouth_lead_s: 0.012       # mouth-opening rate leads speech-energy onsets by this much (docs/concepts/alignment.md)
  max_offset_s: 0.5         # largest residual A/V offset the mouth/energy check searches
  correct: true             # shift the audio by the residual when the check is confident
qa:                         # gates: a take failing one is held back from the shards (a2f takes says why); null turns one off
  min_audio_dbfs: -50       # audio level (95th-percentile frame RMS) under which a take is silent; here: real takes -17 to -14 dBFS, simulated -16 to -14, room tone alone -69
  min_offset_z: 4.0         # confidence (z) of the audio/mouth offset check; align corrects only at z >= 4 (45 s takes here: 4.1-7.1)
  max_offset_s: 0.15        # largest offset that check may find beyond the recorded stamp (rig latencies here: under 0.1 s)
  max_masked_fraction: 0.2  # frames the tracker lost for longer than align.max_gap_frames
  max_dropped_fraction: 0.05  # camera frames dropped
  max_drift_ppm: 250        # audio or video clock against nominal; a rig's take without its audio clock fails (drift unmeasured)
  accept: {}                # TAKE: {gates: [GATE or all], reason: TEXT}: let a take through; written by `a2f qa accept`
features:
  n_mfcc: 13                # 13 MFCCs + deltas + delta-deltas = the paper's 39
  deltas: 2
  n_mels: 40
  lpc: true                 # also FACEGOOD-style LPC (4 x 32 coefficients per frame), what `facegood` models read; false: no column
split:
  seed: 0
  validation: 0.15
  test: 0.2
tune:                       # per actor, before train: a search scored by cross-validation by take (never a test take)
  seed: 0                   # the budget (trials, folds) is the training profile's `tune` (docs/benchmarks.md: what tuning costs)
  batch: 2                  # trials suggested together; on the Ray executor they run at once (each a task on the cluster)
  model: null               # the network searched (e.g. bilstm_attn_32 or facegood); null: the profile's first; its choice serves all of the actor's networks
  pruner: {startup_trials: 1, warmup_epochs: 3}   # a trial whose first fold is worse than the median at an epoch stops
  space:                    # TrainConfig settings and their ranges; the actor's train.actors settings are never searched
                            # (w2 is not searched: on FG's folds w2 0.1 peaked at 6.4 % below the mean pose, w2 0 at 10.0 %)
    lr: {low: 0.0003, high: 0.003, log: true}
    epochs: {low: 3, high: 15}   # the folds train this many epochs (no early stopping); train stops on validation within it
    dropout: {low: 0.0, high: 0.4}
    input_noise: {low: 0.0, high: 0.5}
    attention_std: {choices: [1.0, 4.0]}
    w_vel: {low: 0.0, high: 4.0}   # the velocity term: on FG's folds 1 and 2 beat 0 by 2.6 and 4.3 points and damp the motion (bench/motion.py)
train:
  profile: demo             # demo: small and fast on 2 CPU cores; paper: the paper's settings, for a GPU
  # one item per model: ACTOR/MODEL (e.g. F/bilstm_attn_256), or MODEL for every actor; empty: every actor found
  # in the takes (one not pinned to validation/test) gets the profile's `models`. An actor trains on its subsets.
  models: []
  actors: {}                # per-actor settings over the profile's and over the tune stage's choice, e.g. FG: {lr: 0.001}
  profiles:                 # demo's ensemble: 2 (each network the mean of 2 seeds): on FG's folds +1.5 points, r +0.02 (bench/motion.py)
    # tempo (off): e.g. tempo: [0.8, 0.9, 1.1, 1.2] also trains on slower/faster copies of the training takes at as
    # many steps; on FG's folds +0.5 to +1.0 point over two seeds, r within 0.02: within seed noise (bench/motion.py);
    # pretrain: the pretrain stage trains these networks on `minutes` of synthetic speech (language: en, cmn or mix,
    # capture/data/corpus.yaml; its audio through band_hz, null: the voices' full band) for `epochs`, and every
    # actor's network of that kind and size starts from it (bench/pretrain.py); none without `models`;
    # motion: each held-out or inferred take's predicted motion is scaled, per channel around its own mean, up to
    # this fraction of the training takes' spread (0: off; offline only, not --stream); on FG's folds 0.7 raised the
    # std ratio 0.43 -> 0.61 and the gain 6.5 -> 6.7 % below the mean pose (bench/motion.py);
    demo: {epochs: 15, lr: 0.001, batch_runs: 4, run_length: 25, w2: 0.0, w_vel: 1.0, patience: 4, seed: 0, threads: 1,
           window: 16, dropout: 0.3, input_noise: 0.3, active_std: 0.005, output_init: mean, refit: true, ensemble: 2,
           tune: {trials: 2, folds: 2}, hmm: {states: 12, components: 8, audio_features: 13},
           pretrain: {models: [bilstm_attn_32], minutes: 15, epochs: 10, language: mix, band_hz: 8000, seed: 0}, motion: 0.7,
           models: [bilstm_attn_32, lstm_32, hmm, ridge, mean_pose]}  # longest first: items start in this order
    paper: {epochs: 500, lr: 0.00001, batch_runs: 4, run_length: 25, w2: 0.1, patience: 50, seed: 0, threads: 8,
            tune: {trials: 30, folds: 5}, hmm: {states: 24, components: 12, audio_features: 13},
            models: [bilstm_attn_512, bilstm_attn_256, bilstm_attn_128, lstm_256, facegood, hmm, ridge, mean_pose]}
evaluate:
  preview: true             # render a test take, truth beside the best model, with audio (reports/preview.mp4)
# Where `a2f run` runs items (flags --executor/--address and A2F_EXECUTOR/A2F_RAY_ADDRESS override this):
# executor: {kind: ray, address: "10.0.0.5:6379"}   # a Ray cluster sharing this workspace's filesystem
