"""The dataset stages, in the order data flows through them: ingest -> sync -> qa -> features -> shards, and the
views that read their records. Shared beside them: catalog (rigs and subsets), schema (the records crossing stage
boundaries), rates, audio files and signal filters.

Modules that moved keep working under their old names for a while: `MOVED` maps each old module to its new one
(imports of an old name get the new module and a DeprecationWarning), and `MOVED_CALLS` the stage calls whose
function moved module on its own; the runner reads both for old workspaces' pipelines.yaml.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings

MOVED = {  # a2f 0.x: dataset/ grouped by concept (issue 23)
    "dataset.addtake": "dataset.ingest.addtake", "dataset.addtake_cmd": "dataset.ingest.addtake_cmd",
    "dataset.attach": "dataset.ingest.attach", "dataset.duration": "dataset.ingest.duration",
    "dataset.importer": "dataset.ingest.importer", "dataset.livelink_take": "dataset.ingest.livelink_take",
    "dataset.matrix": "dataset.ingest.matrix", "dataset.names": "dataset.ingest.names",
    "dataset.takerig": "dataset.ingest.takerig", "dataset.align": "dataset.sync.align",
    "dataset.qa_stage": "dataset.qa.stage", "dataset.qa_accept": "dataset.qa.accept",
    "dataset.lpc": "dataset.features.lpc", "dataset.shard": "dataset.shards.stage",
    "dataset.splits": "dataset.shards.splits", "dataset.loader": "dataset.shards.loader",
    "dataset.remote": "dataset.shards.remote", "dataset.takes": "dataset.views.takes",
    "dataset.take_show": "dataset.views.show",
}
MOVED_CALLS = {"dataset.shard:run_features": "dataset.features.stage:run_features"}


class _Alias(importlib.abc.Loader):
    """An old module name: a module of its own whose attributes are the new module's."""

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType | None:
        return None

    def exec_module(self, module: types.ModuleType) -> None:
        new = MOVED[module.__name__]
        warnings.warn(f"{module.__name__} has moved to {new}", DeprecationWarning, stacklevel=2)
        target = importlib.import_module(new)
        module.__getattr__ = lambda name: getattr(target, name)  # type: ignore[method-assign]
        module.__all__ = [n for n in vars(target) if not n.startswith("_")]


class _MovedFinder(importlib.abc.MetaPathFinder):
    """Finds the old names in MOVED (after the real finders: a real module of that name wins)."""

    def find_spec(self, fullname: str, path: object, target: object = None) -> importlib.machinery.ModuleSpec | None:
        if fullname in MOVED:
            return importlib.machinery.ModuleSpec(fullname, _Alias())
        return None


if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
    sys.meta_path.append(_MovedFinder())
