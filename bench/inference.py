"""Per-window latency and throughput of the attention BiLSTM, hidden 128/256/512, on this machine's CPU.

Usage: python bench/inference.py [--threads 2] [--cuda] [--compile] [--workspace WS]
Batched (256 windows), single window (batch 1, the latency of one new frame), and the streaming path
(100 ms chunks: features and network), beside the paper's 0.14 ms network + 0.52 ms features per window
on a GTX 1080. Untrained weights: timing does not depend on them. Pass --cuda to time a GPU too.

Then the ways to run hidden 256 batched faster on this CPU, each against plain PyTorch fp32 timed in the same run
and checked against its output: thread counts, batch shapes, bf16 autocast (AMX on CPUs that have it), int8 dynamic
quantisation, ONNX Runtime, and torch.compile (with --compile: its warm-up takes about 30 s). With --workspace, the
RMSE cost of bf16 and int8 on the held-out test takes of every trained attention-BiLSTM in WS/models.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dataset.features.mfcc import FeatureParams  # noqa: E402
from capture.rigs import builtin  # noqa: E402
from training.infer import Animator, Streamer, bf16_unsupported  # noqa: E402
from training.models.nets import BiLSTMAttention  # noqa: E402


def timed(fn, repeat: int) -> float:
    """Median seconds of `fn()`."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


FLOPS_PER_WINDOW = 278e6  # hidden 256: two BiLSTM layers over 64 steps, attention and the dense layers
PEAK_FP32 = 380e9  # these 2 cores' FP32 peak (AVX-512 FMA), so about 0.73 ms per window at best in FP32


def options(threads: int, compile_too: bool) -> None:
    """Hidden 256, batched: each option against plain PyTorch fp32 in this same run."""
    import warnings

    warnings.filterwarnings("ignore")
    torch.manual_seed(0)
    net = BiLSTMAttention(39, 256, 128).eval()
    x = torch.randn(256, 64, 39)
    with torch.no_grad():
        ref = net(x)

    def per_window(fn, xb=x) -> float:
        with torch.no_grad():
            return timed(lambda: fn(xb), 5) / len(xb)

    base = per_window(net)
    rows = [("PyTorch fp32, batch 256 (the baseline)", base, 0.0)]
    for t in sorted({1, threads}):
        torch.set_num_threads(t)
        rows.append((f"PyTorch fp32, {t} thread(s)", per_window(net), 0.0))
    torch.set_num_threads(threads)
    for b in (64, 1024):
        rows.append((f"PyTorch fp32, batch {b}" + (" (a2f infer's batch)" if b == 64 else ""),
                     per_window(net, torch.randn(b, 64, 39)), 0.0))
    no_bf16 = bf16_unsupported("cpu")
    if no_bf16:
        print(f"bf16 autocast not timed: {no_bf16} (a2f infer --precision bf16 runs fp32 here)")
    else:
        with torch.autocast("cpu", dtype=torch.bfloat16):
            with torch.no_grad():
                diff = float((net(x).float() - ref).abs().max())
            rows.append(("bf16 autocast, batch 256", per_window(net), diff))
            rows.append(("bf16 autocast, batch 64 (a2f infer --precision bf16)", per_window(net, torch.randn(64, 64, 39)), diff))
    q = torch.ao.quantization.quantize_dynamic(net, {torch.nn.LSTM, torch.nn.Linear}, dtype=torch.qint8)
    with torch.no_grad():
        rows.append(("int8 dynamic quantisation, batch 256", per_window(q), float((q(x) - ref).abs().max())))
    rows.append(onnx_row(net, x, ref, threads))
    if compile_too:
        compiled = torch.compile(net)
        t0 = time.perf_counter()
        with torch.no_grad():
            diff = float((compiled(x) - ref).abs().max())
        rows.append((f"torch.compile (warm-up {time.perf_counter() - t0:.0f} s), batch 256", per_window(compiled), diff))
    print(f"\nhidden 256, batched, {threads} threads: each against PyTorch fp32 in this run; real time needs 30 windows/s")
    print(f"{'option':<52} {'ms/window':>9} {'x fp32':>7} {'x real time':>11} {'max |diff|':>10}")
    for name, secs, diff in rows:
        print(f"{name:<52} {1000 * secs:9.3f} {base / secs:7.2f} {1 / (30 * secs):11.1f} {diff:10.1e}")
    floor = FLOPS_PER_WINDOW / PEAK_FP32
    best = min(secs for _, secs, _ in rows)
    print(f"FP32 floor of these cores: {1000 * floor:.2f} ms per window ({FLOPS_PER_WINDOW / 1e6:.0f} MFLOP at "
          f"{PEAK_FP32 / 1e9:.0f} GFLOP/s); fastest here {1000 * best:.2f} ms, {floor / best:.2f}x the FP32 floor's speed "
          + ("" if no_bf16 else "(bf16 runs on AMX tiles where the CPU has amx_bf16, whose peak is above the FP32 one)"))


def onnx_row(net, x, ref, threads: int) -> tuple[str, float, float]:
    """ONNX Runtime on the CPU, the network exported as a2f export does (opset 17, dynamic batch)."""
    import io

    import onnxruntime as ort

    buf = io.BytesIO()
    torch.onnx.export(net, (x,), buf, input_names=["x"], output_names=["y"], dynamic_axes={"x": {0: "b"}, "y": {0: "b"}},
                      opset_version=17, dynamo=False)
    so = ort.SessionOptions()
    so.intra_op_num_threads, so.inter_op_num_threads = threads, 1
    sess = ort.InferenceSession(buf.getvalue(), so, providers=["CPUExecutionProvider"])
    xn = x.numpy()
    secs = timed(lambda: sess.run(None, {"x": xn}), 5) / len(xn)
    diff = float(np.abs(sess.run(None, {"x": xn})[0] - ref.numpy()).max())
    return "ONNX Runtime, batch 256", secs, diff


def precision_cost(ws: Path) -> None:
    """RMSE (0-1) on each trained attention-BiLSTM's held-out test takes: fp32 against bf16 and int8."""
    from dataset.shards.loader import load_takes, read_manifest
    from training.infer import Animator
    from training.trainer import predict_takes, rmse

    manifest = read_manifest(ws / "shards")
    print(f"\nRMSE cost on held-out takes ({ws}): model, set, fp32, bf16, int8")
    for model_dir in sorted((ws / "models").glob("*/bilstm_attn_*")):
        a = Animator.load(model_dir / "best.pt")
        actor = model_dir.parent.name
        subsets = [s for s, rec in manifest["subsets"].items() if rec["actor"] == actor]
        takes = load_takes(ws / "shards", subsets, "test")
        if not takes:
            continue
        q = torch.ao.quantization.quantize_dynamic(a.net, {torch.nn.LSTM, torch.nn.Linear}, dtype=torch.qint8)
        fp32 = rmse(predict_takes(a.net, takes, a.mean, a.std, window=a.params.window_frames, future=a.future), takes)
        bf16 = float("nan")  # not measurable where this CPU cannot run a bf16 LSTM (said once, in options())
        if not bf16_unsupported("cpu"):
            with torch.autocast("cpu", dtype=torch.bfloat16):
                bf16 = rmse([p.astype(np.float32) for p in predict_takes(
                    a.net, takes, a.mean, a.std, window=a.params.window_frames, future=a.future)], takes)
        int8 = rmse(predict_takes(q, takes, a.mean, a.std, window=a.params.window_frames, future=a.future), takes)
        print(f"{actor}/{model_dir.name:<16} {','.join(subsets):<12} {fp32:.5f}  {bf16:.5f} ({bf16 - fp32:+.5f})  "
              f"{int8:.5f} ({int8 - fp32:+.5f})")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--cuda", action="store_true")
    ap.add_argument("--compile", action="store_true", help="also time torch.compile (about 30 s of warm-up)")
    ap.add_argument("--workspace", type=Path, help="a workspace with trained models: RMSE cost of bf16 and int8")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    devices = ["cpu"] + (["cuda"] if args.cuda and torch.cuda.is_available() else [])
    if args.cuda and "cuda" not in devices:
        print("--cuda: no CUDA device here (torch.cuda.is_available() is False): GPU not measured")
    elif args.cuda:
        print(f"GPU: {torch.cuda.get_device_name(0)}")
    audio = (np.random.default_rng(0).normal(0, 0.1, 44100 * 10)).astype(np.float32)
    print(f"torch {torch.__version__}, {args.threads} CPU threads; paper (GTX 1080): 0.14 ms network + 0.52 ms features per window")
    print("device  hidden  batched_ms/window  windows/s  single_ms  stream_ms/frame(features+net)")
    for device in devices:
        for hidden in (128, 256, 512):
            net = BiLSTMAttention(39, hidden, max(32, hidden // 2)).eval().to(device)
            xb = torch.randn(256, 64, 39, device=device)
            x1 = torch.randn(1, 64, 39, device=device)

            def run(x):
                with torch.no_grad():
                    net(x)
                if device == "cuda":
                    torch.cuda.synchronize()

            batched = timed(lambda: run(xb), 5) / 256
            single = timed(lambda: run(x1), 20)
            stream = float("nan")
            if device == "cpu":
                a = Animator(net, torch.zeros(39), torch.ones(39), FeatureParams(), "bilstm_attn", builtin("faceshift51"))
                s = Streamer(a)
                chunk = 4410
                for i in range(0, len(audio), chunk):
                    s.push(audio[i:i + chunk], final=i + chunk >= len(audio))
                stream = float(np.median(s.compute_s))
            print(f"{device:>6}  {hidden:>6}  {1000 * batched:17.3f}  {1 / batched:9.0f}  {1000 * single:9.2f}  {1000 * stream:12.2f}")
    options(args.threads, args.compile)
    if args.workspace:
        precision_cost(args.workspace)


if __name__ == "__main__":
    main()
