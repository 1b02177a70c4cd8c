"""Completion cost on this machine: latency, peak memory, parameters and FLOPs; prints JSON.

    .venv/bin/python benchmarks/complete.py                 # CPU, 2 threads, the default `small` arch
    .venv/bin/python benchmarks/complete.py --device cuda   # on a GPU

Latency is per completion of one partial map (crop, both chains in lockstep, decode, paste) with
an untrained model of the given architecture: the cost does not depend on the weights. With
`--head categorical` it also times navigation's first-step belief (`Completer.beliefs`: one call
of each network, what `plmd navigate --plmd` reads by default). FLOPs count
the multiply-accumulates of every Conv2d and Linear through forward hooks (FLOPs = 2 x MACs);
elementwise ops are left out, as usual. Each resolution runs in its own subprocess so that peak RSS
is per resolution.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np


def conv_linear_macs(net, *inputs) -> int:
    import torch
    from torch import nn

    total = 0

    def conv_hook(m, inp, out):
        nonlocal total
        kh, kw = m.kernel_size
        total += out.numel() * (m.in_channels // m.groups) * kh * kw

    def linear_hook(m, inp, out):
        nonlocal total
        total += out.numel() * m.in_features

    handles = []
    for m in net.modules():
        if isinstance(m, nn.Conv2d):
            handles.append(m.register_forward_hook(conv_hook))
        elif isinstance(m, nn.Linear):
            handles.append(m.register_forward_hook(linear_hook))
    with torch.inference_mode():
        net(*inputs)
    for h in handles:
        h.remove()
    return total


def measure(arch: str, resolution: int, steps_list: list[int], device: str, threads: int, repeats: int,
            variant: str, latency: bool, head: str = "image", precision: str = "fp32") -> dict:
    import torch

    torch.set_num_threads(threads)
    from plmd_cli.data.synthetic import SyntheticConfig, synthetic_pair
    from plmd_cli.diffusion.complete import Completer
    from plmd_cli.diffusion.model import ModelConfig, PlmdModel
    from plmd_cli.diffusion.nets import count_parameters
    from plmd_cli.labelmap import load_palette

    pal = load_palette("plmd")
    torch.manual_seed(0)
    model = PlmdModel(ModelConfig(variant=variant, arch=arch, resolution=resolution, T=100, head=head), pal).to(device).eval()
    x = torch.rand(1, 3, resolution, resolution, device=device)
    t = torch.tensor([50], device=device)
    macs_main = conv_linear_macs(model.main_net, x, x, t, x if model.has_guide else None)
    macs_guide = conv_linear_macs(model.guide_net, x, x, t) if model.has_guide else 0
    out = {
        "arch": arch, "variant": variant, "head": head, "precision": precision, "resolution": resolution,
        "device": device, "threads": threads,
        "parameters": {"main": count_parameters(model.main_net),
                       "guide": count_parameters(model.guide_net) if model.has_guide else 0},
        "gmacs_per_step": round((macs_main + macs_guide) / 1e9, 4),
        "gflops_per_step": round(2 * (macs_main + macs_guide) / 1e9, 4),
        "gflops_per_completion": {str(s): round(2 * s * (macs_main + macs_guide) / 1e9, 2) for s in steps_list},
    }
    if latency:
        completer = Completer(model, device=device, crop="none", precision=precision)
        _, inp = synthetic_pair(np.random.default_rng(0), pal, SyntheticConfig(resolution=resolution))
        completer.complete_labels(inp, steps=5)  # warm-up (allocator, oneDNN kernels)
        lat = {}
        for s in steps_list:
            times = []
            for r in range(repeats):
                if device.startswith("cuda"):
                    torch.cuda.synchronize()
                t0 = time.perf_counter()
                completer.complete_labels(inp, steps=s, seed=r)
                if device.startswith("cuda"):
                    torch.cuda.synchronize()
                times.append(time.perf_counter() - t0)
            lat[str(s)] = {"median_s": round(float(np.median(times)), 4), "min_s": round(min(times), 4),
                           "per_network_call_ms": round(1000 * float(np.median(times)) / (s * (2 if model.has_guide else 1)), 2)}
        out["latency_per_completion"] = lat
        if head == "categorical":  # navigation's first-step belief (--plmd-belief first-step): one call per net
            times = []
            for r in range(repeats):
                t0 = time.perf_counter()
                completer.beliefs([inp], steps=steps_list[-1], seed=r)
                times.append(time.perf_counter() - t0)
            out["latency_first_step_belief"] = {"median_s": round(float(np.median(times)), 4), "min_s": round(min(times), 4)}
        # Linux reports ru_maxrss in KiB.
        out["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
        if device.startswith("cuda"):
            out["peak_cuda_mb"] = round(torch.cuda.max_memory_allocated() / 2**20, 1)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arch", default="small")
    ap.add_argument("--variant", default="plmd")
    ap.add_argument("--head", default="image", help="image | categorical")
    ap.add_argument("--precision", default="fp32", help="fp32 | auto (bf16 autocast where the CPU has it)")
    ap.add_argument("--resolutions", default="128,256")
    ap.add_argument("--steps", default="100,50,25")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--paper-flops", action="store_true", default=True,
                    help="Also count FLOPs (no latency) of the paper-sized architecture.")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # internal: run one resolution, print its JSON
    args = ap.parse_args()
    steps = [int(s) for s in args.steps.split(",")]
    if args.one:
        arch, res, latency = args.one.split(":")
        print(json.dumps(measure(arch, int(res), steps, args.device, args.threads, args.repeats, args.variant,
                                 latency == "1", args.head, args.precision)))
        return
    runs = [(args.arch, int(r), "1") for r in args.resolutions.split(",")]
    if args.paper_flops and args.arch != "paper":
        runs += [("paper", int(r), "0") for r in args.resolutions.split(",")]
    results = []
    load_before = round(os.getloadavg()[0], 2)
    env = dict(os.environ, OMP_NUM_THREADS=str(args.threads))
    for arch, res, latency in runs:
        print(f"benchmark: {arch} at {res} px{' (FLOPs only)' if latency == '0' else ''} ...", file=sys.stderr)
        proc = subprocess.run([sys.executable, __file__, "--one", f"{arch}:{res}:{latency}", "--steps", args.steps,
                               "--device", args.device, "--threads", str(args.threads), "--repeats", str(args.repeats),
                               "--variant", args.variant, "--head", args.head, "--precision", args.precision],
                              capture_output=True, text=True, env=env)
        if proc.returncode:
            sys.exit(proc.stderr)
        results.append(json.loads(proc.stdout))
    import torch

    from plmd_cli.core.provenance import machine
    from plmd_cli.diffusion.device import cpu_supports_bf16

    # Load average: on a shared machine other processes inflate the latencies; read them with it.
    print(json.dumps({"machine": machine() | {"cpu_bf16": cpu_supports_bf16(), "torch": torch.__version__,
                                              "loadavg_1m_before": load_before,
                                              "loadavg_1m_after": round(os.getloadavg()[0], 2)},
                      "results": results}, indent=2))


if __name__ == "__main__":
    main()
