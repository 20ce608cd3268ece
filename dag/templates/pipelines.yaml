# a2f pipeline: one stage per folder, run with `a2f run`, inspected with `a2f status` / `a2f dag`.
# Paths are relative to this workspace; ${item} is one foreach value. See docs/concepts/data-flow.md for the data flow.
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
  import:
    desc: the take's solver export (Faceshift-style or Live Link Face CSV, or a names + matrix pair) as a table in its rig's channel order
    call: dataset.ingest.importer:run
    foreach: {glob: "raw/*/*/"}
    deps: ["raw/${item}/"]
    params: [import]
    outs: ["imported/${item}/"]
  align:
    desc: blendshapes on an exact 30 FPS grid, audio at 44.1 kHz placed so frame k owns samples [1470k, 1470(k+1))
    call: dataset.sync.align:run
    foreach: {glob: "raw/*/*/"}
    deps: ["raw/${item}/", "imported/${item}/"]
    params: [align]
    outs: ["aligned/${item}/"]
  qa:
    desc: every aligned take against the QA gates (params qa.*); a take failing one is held back from the shards
    call: dataset.qa.stage:run
    deps: [aligned/]
    params: [qa]
    outs: [qa/]
  features:
    desc: MFCC + deltas per video frame beside the aligned targets, one take at a time
    call: dataset.features.stage:run_features
    foreach: {glob: "raw/*/*/"}
    deps: ["raw/${item}/", "aligned/${item}/"]
    params: [features]
    outs: ["features/${item}/"]
  shard:
    desc: every take that passes QA as a Hive-partitioned Parquet dataset (subset=, split=) with manifest.json
    call: dataset.shards.stage:run_shards
    deps: [features/, qa/]
    params: [features, split]
    outs: [shards/]
  pretrain:
    desc: the profile's pretrain.models trained on synthetic speech (eSpeak NG voices, the simulator's visemes); every actor's network of that kind and size starts from it
    call: training.pretrain:run
    params: [features, train.profile, train.profiles]
    outs: [pretrained/]
  tune:
    desc: per actor, an Optuna search over tune.space scored by cross-validation by take (non-test takes only)
    call: training.tune:run
    foreach: {call: "training.tune:tune_items"}
    deps: ["shards/_actors/${item}.json", pretrained/]
    params: [tune, train.profile, train.profiles, train.actors]
    outs: ["tuned/${item}/"]
  train:
    desc: one model per actor and kind (each actor's subsets, as the catalog declares them), early-stopped on validation takes
    call: training.stage:run
    foreach: {call: "training.items:train_items"}
    deps: [shards/, tuned/, pretrained/]
    params: [train.profile, train.profiles, train.actors]
    resources: {cpus: 1, gpus: 0}   # gpus: 1 to place each model on a GPU node (Ray), never changes results
    outs: ["models/${item}/"]
  evaluate:
    desc: held-out RMSE per set and model in Table 1's shape (simulated and real speech apart), plots, loss curves and a preview video
    call: training.evaluate:run
    deps: [models/, shards/, aligned/, qa/, tuned/]
    params: [evaluate]
    outs: [reports/]
