"""dataset/ grouped by concept: the old stage calls of earlier workspaces and the old module names still resolve."""

from __future__ import annotations

import importlib
import warnings

import pytest

from dag.moved import moved_call

OLD_CALLS = ["dataset.importer:run", "dataset.align:run", "dataset.qa_stage:run", "dataset.shard:run_features",
             "dataset.shard:run_shards"]  # the template's calls before the move


@pytest.mark.parametrize("old", OLD_CALLS)
def test_every_stage_call_of_the_old_template_resolves_to_a_function(old):
    new = moved_call(old)
    assert new is not None and new != old
    module, func = new.split(":")
    assert callable(getattr(importlib.import_module(module), func))


def test_the_template_uses_only_new_paths():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "dag" / "templates" / "pipelines.yaml").read_text()
    assert all(old not in text for old in OLD_CALLS)
    assert "dataset.ingest.importer:run" in text and "dataset.features.stage:run_features" in text


def test_an_old_module_name_gives_the_new_module_objects_with_a_deprecation_warning():
    from dataset.shards.loader import load_takes

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        old = importlib.import_module("dataset.loader")
    assert old.load_takes is load_takes
    assert [str(w.message) for w in caught if w.category is DeprecationWarning] == [
        "dataset.loader has moved to dataset.shards.loader"]
