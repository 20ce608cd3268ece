# a2f pipeline: one stage per folder, run with `a2f run`, inspected with `a2f status` / `a2f dag`.
# Paths are relative to this workspace; ${item} is one foreach value. See README.md for the data flow.
stages:
  capture:
    desc: raw session folders (session.json, audio.wav, solver.csv) from the synthetic performer and its rig faults
    call: capture.stage:run
    foreach: {param: capture.takes}
    params: [capture.seed, capture.take_seconds, capture.faults]
    outs: ["raw/${item}/"]
