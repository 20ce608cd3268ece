"""dvc.yaml files written for a2f's DVC feature suite: one per feature, and a few combining many.

Each entry: the text of ./dvc.yaml (None: the repository has none at its root), the files the workspace starts
with (more dvc.yaml files among them: DVC's repository of several pipelines), files beside the workspace (`outside`:
external deps), and a params or dep change with the stages (instances) DVC reruns after it. Commands use only sh,
echo, cat and tr, so that `dvc repro` and `a2f run` can both run them.
"""

from __future__ import annotations

PARAMS = "train:\n  lr: 0.1\n  epochs: 2\nprep:\n  factor: 2\nnames: [a, b]\n"
INPUTS = {"data/a.txt": "alpha\n", "data/b.txt": "beta\n", "params.yaml": PARAMS}

FEATURES: dict[str, dict] = {
    "plain": {"yaml": """
stages:
  copy:
    cmd: cat data/a.txt > out.txt
    deps: [data/a.txt]
    outs: [out.txt]
""", "change": ("data/a.txt", "ALPHA\n"), "rerun": ["copy"]},
    "foreach_list": {"yaml": """
stages:
  up:
    foreach: [a, b]
    do:
      cmd: tr a-z A-Z < data/${item}.txt > up_${item}.txt
      deps:
        - data/${item}.txt
      outs:
        - up_${item}.txt
  join:
    cmd: cat up_a.txt up_b.txt > joined.txt
    deps: [up_a.txt, up_b.txt]
    outs: [joined.txt]
""", "change": ("data/b.txt", "bravo\n"), "rerun": ["up@b"]},
    "foreach_dict": {"yaml": """
stages:
  size:
    foreach:
      small: {n: 1, tag: s}
      big: {n: 2, tag: b}
    do:
      cmd: echo ${key} ${item.n} ${item.tag} > size_${key}.txt
      outs:
        - size_${key}.txt
"""},
    "foreach_list_of_dicts": {"yaml": """
stages:
  fit:
    foreach:
      - {name: one, lr: 0.1}
      - {name: two, lr: 0.2}
    do:
      cmd: echo ${item.name} ${item.lr} > fit_${item.name}.txt
      outs:
        - fit_${item.name}.txt
"""},
    "foreach_from_params": {"yaml": """
stages:
  each:
    foreach: ${names}
    do:
      cmd: cat data/${item}.txt > each_${item}.txt
      deps:
        - data/${item}.txt
      outs:
        - each_${item}.txt
"""},
    "matrix": {"yaml": """
stages:
  grid:
    matrix:
      lr: [0.1, 0.2]
      depth: [1, 2]
    cmd: echo ${item.lr} ${item.depth} > grid_${item.lr}_${item.depth}.txt
    outs:
      - grid_${item.lr}_${item.depth}.txt
"""},
    "vars_inline_and_file": {"yaml": """
vars:
  - greeting: hello
  - shared.yaml:who
stages:
  greet:
    vars:
      - punct: "!"
    cmd: echo ${greeting} ${who}${punct} > greet.txt
    outs: [greet.txt]
""", "files": {"shared.yaml": "who: world\nunused: 1\n"}},
    "params_interpolated": {"yaml": """
stages:
  train:
    cmd: echo lr=${train.lr} epochs=${train.epochs} > model.txt
    params: [train.lr, train.epochs]
    outs: [model.txt]
  report:
    cmd: cat model.txt > report.txt
    deps: [model.txt]
    outs: [report.txt]
""", "change": ("params.yaml", "train:\n  lr: 0.3\n  epochs: 2\nprep:\n  factor: 2\nnames: [a, b]\n"),
        "rerun": ["train"]},
    "params_other_file": {"yaml": """
stages:
  model:
    cmd: echo model > model.txt
    params:
      - train.lr
      - extra.yaml: [depth]
    outs: [model.txt]
  other:
    cmd: echo other > other.txt
    params:
      - prep.factor
    outs: [other.txt]
""", "files": {"extra.yaml": "depth: 3\nwidth: 8\n"}, "change": ("extra.yaml", "depth: 4\nwidth: 8\n"),
        "rerun": ["model"]},
    "params_file_without_keys": {"yaml": """
stages:
  all:
    cmd: echo all > all.txt
    params:
      - extra.yaml:
    outs: [all.txt]
  some:
    cmd: echo some > some.txt
    params:
      - extra.yaml: [depth]
    outs: [some.txt]
""", "files": {"extra.yaml": "depth: 3\nwidth: 8\n"}, "change": ("extra.yaml", "depth: 3\nwidth: 9\n"),
        "rerun": ["all"]},
    "wdir": {"yaml": """
stages:
  inner:
    wdir: sub
    cmd: cat ../data/a.txt > made.txt
    deps: [../data/a.txt]
    outs: [made.txt]
  outer:
    cmd: cat sub/made.txt > outer.txt
    deps: [sub/made.txt]
    outs: [outer.txt]
""", "files": {"sub/.keep": ""}, "change": ("data/a.txt", "a, changed\n"), "rerun": ["inner"]},
    "outs_with_options": {"yaml": """
stages:
  keep:
    cmd: echo kept > kept.txt && echo log > log.txt
    outs:
      - kept.txt:
          cache: false
      - log.txt:
          persist: false
          desc: a log
"""},
    "persisted_and_plain_outs": {"yaml": """
stages:
  grow:
    cmd: echo run >> grown.txt && echo run >> plain.txt
    outs:
      - grown.txt:
          persist: true
      - plain.txt
""", "files": {"grown.txt": "old\n", "plain.txt": "old\n"}},
    "metrics_and_plots": {"yaml": """
stages:
  evaluate:
    cmd: >-
      echo '{"acc": 0.9}' > metrics.json && echo 'x,y' > plot.csv
    metrics:
      - metrics.json:
          cache: false
    plots:
      - plot.csv:
          x: x
          y: y
metrics: [metrics.json]
plots:
  - plot.csv
"""},
    "always_frozen_desc_meta": {"yaml": """
stages:
  stamp:
    desc: writes a stamp
    meta: {owner: data-team}
    cmd: echo stamp > stamp.txt
    outs: [stamp.txt]
    always_changed: true
  cold:
    cmd: echo cold > cold.txt
    outs: [cold.txt]
    frozen: true
""", "files": {"cold.txt": "made before it was frozen\n"}},
    "top_level_keys": {"yaml": """
params:
  - extra.yaml
artifacts:
  model:
    path: model.txt
    type: model
datasets:
  - name: raw
    type: dvc
    url: .
    path: data
stages:
  model:
    cmd: echo m > model.txt
    outs: [model.txt]
""", "files": {"extra.yaml": "depth: 3\n"}},
    "anchors_and_empty_outs": {"yaml": """
stages:
  first:
    deps: &inputs [data/a.txt, data/b.txt]
    cmd: cat data/a.txt > first.txt
    outs: [first.txt]
  check:
    deps: *inputs
    cmd: cat data/b.txt
    outs: []
"""},
    "combined": {"yaml": """
vars:
  - shared.yaml
  - sizes: [1, 2]
stages:
  up:
    foreach: ${names}
    do:
      cmd: tr a-z A-Z < data/${item}.txt > up/${item}.txt
      deps:
        - data/${item}.txt
      params: [prep.factor]
      outs:
        - up/${item}.txt
  fit:
    matrix:
      size: ${sizes}
      name: ${names}
    cmd: cat up/${item.name}.txt > fit/${item.name}_${item.size}.txt && echo ${train.lr} >> fit/${item.name}_${item.size}.txt
    deps:
      - up/${item.name}.txt
    params: [train.lr]
    outs:
      - fit/${item.name}_${item.size}.txt
  report:
    wdir: fit
    cmd: >-
      cat a_1.txt b_2.txt > ../report.txt && echo '{"n": 2}' > ../score.json
    deps: [a_1.txt, b_2.txt]
    params:
      - ../shared.yaml: [who]
    outs: [../report.txt]
    metrics:
      - ../score.json:
          cache: false
""", "files": {"shared.yaml": "who: world\n", "up/.keep": "", "fit/.keep": ""},
        "change": ("params.yaml", "train:\n  lr: 0.5\n  epochs: 2\nprep:\n  factor: 2\nnames: [a, b]\n"),
        "rerun": ["fit@1-a", "fit@1-b", "fit@2-a", "fit@2-b"]},
    "wdir_params_and_vars": {"yaml": """
stages:
  tune:
    wdir: conf
    vars:
      - local.yaml
    cmd: echo ${depth} > ../tuned.txt
    params: [lr]
    outs: [../tuned.txt]
""", "files": {"conf/params.yaml": "lr: 0.3\n", "conf/local.yaml": "depth: 7\n"},
        "change": ("conf/params.yaml", "lr: 0.4\n"), "rerun": ["tune"]},
    "repository_of_pipelines": {"yaml": """
stages:
  base:
    cmd: cat data/a.txt > base.txt
    deps: [data/a.txt]
    outs: [base.txt]
""", "files": {
        "sub/params.yaml": "scale: 3\nnames: [x, y]\n",
        "sub/dvc.yaml": """
stages:
  use:
    cmd: cat ../base.txt > used.txt && echo ${scale} >> used.txt
    deps: [../base.txt]
    params: [scale]
    outs: [used.txt]
  each:
    foreach: ${names}
    do:
      wdir: ..
      cmd: cat sub/used.txt > each_${item}.txt
      deps: [sub/used.txt]
      outs:
        - each_${item}.txt
""",
        "deep/er/dvc.yaml": """
stages:
  last:
    wdir: ../..
    cmd: cat each_x.txt each_y.txt > last.txt
    deps: [each_x.txt, each_y.txt]
    outs: [last.txt]
"""}, "change": ("sub/params.yaml", "scale: 4\nnames: [x, y]\n"), "rerun": ["sub/dvc.yaml:use"]},
    "pipelines_folder_and_dvcignore": {"yaml": None, "files": {
        "pipelines/dvc.yaml": """
stages:
  make:
    wdir: ..
    cmd: tr a-z A-Z < data/b.txt > made.txt
    deps: [data/b.txt]
    params: [prep.factor]
    outs: [made.txt]
""",
        ".dvcignore": "scratch/\n",
        "scratch/dvc.yaml": "stages:\n  never:\n    cmd: echo no > never.txt\n    outs: [never.txt]\n"},
        "change": ("params.yaml", PARAMS.replace("factor: 2", "factor: 5")), "rerun": ["pipelines/dvc.yaml:make"]},
    "matrix_key": {"yaml": """
stages:
  grid:
    matrix:
      lr: [0.1, 0.2]
      model: [{depth: 1}, small]
    cmd: echo ${key} ${item.lr} > grid_${key}.txt
    outs:
      - grid_${key}.txt
"""},
    "external_dep": {"yaml": """
stages:
  norm:
    cmd: tr a-z A-Z < ../dcp/norm_data/x.csv > norm.csv
    deps:
      - ../dcp/norm_data/x.csv
    outs: [norm.csv]
""", "outside": {"dcp/norm_data/x.csv": "a,b\n1,2\n"}, "change": ("../dcp/norm_data/x.csv", "a,b\n3,4\n"),
        "rerun": ["norm"]},
    "cmd_dict_unpacking_and_escapes": {"yaml": """
vars:
  - args: {lr: 0.1, fast: true, slow: false, name: two words, sizes: [1, 2], nested: {depth: 3}}
stages:
  flags:
    cmd: echo ${args} '\\${not_a_var}' > flags.txt
    outs: [flags.txt]
"""},
}
