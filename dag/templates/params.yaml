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
