"""`a2f export`: a bilstm_attn or facegood checkpoint as ONNX (normalisation folded in), checked against PyTorch with
onnxruntime."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import torch

from dag import durable

from .infer import Animator
from .inputs import source

EXPORTED_KINDS = ("bilstm_attn", "facegood")


class Exported(torch.nn.Module):
    """Raw input windows in (64 x 39 MFCC, or 16 x 128 LPC for facegood), the rig's channels (0-1, clamped) out."""

    def __init__(self, animator: Animator) -> None:
        super().__init__()
        self.net = animator.net
        self.register_buffer("mean", animator.mean.clone())
        self.register_buffer("std", animator.std.clone())

    def forward(self, windows: torch.Tensor) -> torch.Tensor:
        """(batch, window, dim) to (batch, channels)."""
        return self.net((windows - self.mean) / self.std).clamp(0, 1)


def _label(path: Path, animator: Animator) -> None:
    """Name the output's channels in the model's metadata (`a2f.channels`, a JSON list in output order) and its input
    (`a2f.features`: the window's frames, the features per frame, the column, and window_future when the window is not
    centred: the frame is then row window_frames - 1 - window_future)."""
    import json

    import onnx

    model = onnx.load(str(path))
    future = {} if animator.future is None else {"window_future": animator.future}  # absent: centred on the frame
    meta = {"a2f.rig": animator.rig.name, "a2f.channels": json.dumps(list(animator.rig.channels)),
            "a2f.features": json.dumps({"window_frames": animator.params.window_frames, "dim": int(animator.mean.shape[0]),
                                        "input": source(animator.kind).column, **future})}
    if animator.restores:  # what `a2f infer` does to a whole take's output
        meta["a2f.motion"] = json.dumps({"target": animator.motion, "truth_std": [round(float(v), 6) for v in animator.truth_std],
                                         "rule": "per channel over a whole take: mean + clip(target * truth_std / std, 1, 4)"
                                                 " * (y - mean), then clip to 0-1 (y on the 0-1 scale)"})
    for key, value in meta.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    model.graph.doc_string = (f"a2f {animator.kind}: {source(animator.kind).column.upper()} windows -> {animator.rig.width} "
                              f"channels of rig {animator.rig.name}")
    onnx.save(model, str(path))


def export(checkpoint: Path, out: Path, tolerance: float = 1e-4) -> float:
    """Write the ONNX file atomically and return the largest difference from PyTorch on random windows."""
    import onnxruntime as ort

    animator = Animator.load(checkpoint)
    if animator.kind not in EXPORTED_KINDS:
        raise ValueError(f"{checkpoint}: a {animator.kind} model; export takes {' or '.join(EXPORTED_KINDS)} checkpoints")
    module = Exported(animator).eval()
    p, dim = animator.params, int(animator.mean.shape[0])
    sample = animator.mean + animator.std * torch.randn(8, p.window_frames, dim, generator=torch.Generator().manual_seed(0))
    with durable.replacing(out) as tmp:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(module, (sample,), str(tmp), input_names=["windows"], output_names=["blendshapes"],
                              dynamic_axes={"windows": {0: "batch"}, "blendshapes": {0: "batch"}}, opset_version=17,
                              dynamo=False)
        _label(tmp, animator)
        session = ort.InferenceSession(str(tmp), providers=["CPUExecutionProvider"])
        worst = 0.0
        for batch in (1, 8, 33):
            x = animator.mean + animator.std * torch.randn(batch, p.window_frames, dim, generator=torch.Generator().manual_seed(batch))
            with torch.no_grad():
                ref = module(x).numpy()
            got = session.run(None, {"windows": x.numpy().astype(np.float32)})[0]
            worst = max(worst, float(np.abs(got - ref).max()))
        if worst > tolerance:
            raise ValueError(f"{out}: ONNX output differs from PyTorch by {worst:.2e} (> {tolerance:g}); not written")
    return worst


def cmd_export(args) -> int:
    """CLI entry of `a2f export`."""
    from dag.errors import UserError

    from .checkpoint import CheckpointError

    try:
        worst = export(Path(args.checkpoint), Path(args.o))
    except (CheckpointError, ValueError) as exc:
        raise UserError(str(exc), code=2) from None
    print(f"wrote {args.o}; onnxruntime matches PyTorch within {worst:.1e}")
    return 0
