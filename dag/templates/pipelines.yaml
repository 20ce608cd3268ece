# a2f pipeline: one stage per folder, run with `a2f run`, inspected with `a2f status` / `a2f dag`.
# Paths are relative to this workspace; ${item} is one foreach value. See README.md for the data flow.
stages:
  fixtures:
    desc: recorded takes of the synthetic performer (RGB-D through depthai, host audio, solver export, truth.json)
    call: capture.stage:simulate
    foreach: {param: capture.takes}
    params: [capture.seed, capture.take_seconds, capture.faults, capture.video]
    outs: ["fixtures/${item}/"]
  capture:
    desc: each fixture replayed through the depthai capture pipeline into a raw session folder
    call: capture.stage:replay
    foreach: {param: capture.takes}
    deps: ["fixtures/${item}/"]
    outs: ["raw/${item}/"]
