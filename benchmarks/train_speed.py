"""Training throughput on this machine: samples/s per architecture, head and precision; prints JSON.

    .venv/bin/python benchmarks/train_speed.py                        # 2 threads, 128 px
    .venv/bin/python benchmarks/train_speed.py --archs small,deep --threads 1 --steps 6

Every configuration trains the same synthetic 128 px pairs for `--warmup` + `--steps` optimiser
steps of one stage (the obstacle net, or the oneshot net), in one process, one after another, so
the numbers of one run are comparable with each other (timings on a shared 2-core machine are
noisy across runs). Precision "bf16" is autocast with channels_last, as `plmd train` uses it.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--archs", default="small,medium,deep")
    ap.add_argument("--heads", default="image,categorical")
    ap.add_argument("--precisions", default="fp32,bf16")
    ap.add_argument("--oneshot", action="store_true", help="also time the oneshot baseline (deep arch)")
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--steps", type=int, default=8)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()

    import torch

    torch.set_num_threads(args.threads)
    from plmd_cli.data.synthetic import SyntheticConfig, write_dataset
    from plmd_cli.diffusion.device import cpu_supports_bf16
    from plmd_cli.diffusion.train import TrainConfig, train

    results = []
    with tempfile.TemporaryDirectory() as tmp:
        data = write_dataset(f"{tmp}/data", scenes=4, pairs_per_scene=4, cfg=SyntheticConfig(resolution=args.resolution))
        runs = [(a, h, p, "plmd") for a in args.archs.split(",") for h in args.heads.split(",")
                for p in args.precisions.split(",")]
        if args.oneshot:
            runs += [("deep", "categorical", p, "oneshot") for p in args.precisions.split(",")]
        skipped = ["bf16"] if "bf16" in args.precisions.split(",") and not cpu_supports_bf16() else []
        if skipped:  # one JSON document either way; a CPU without native bf16 times fp32 only
            print("this CPU has no native bf16: bf16 runs skipped", file=sys.stderr)
        for arch, head, precision, variant in [r for r in runs if r[2] not in skipped]:
            times = []

            def tick(stage, done, total, status, times=times):
                if stage != "cache":
                    times.append(time.perf_counter())

            cfg = TrainConfig.from_flat(
                data=str(data), out=f"{tmp}/{arch}-{head}-{precision}-{variant}", variant=variant, arch=arch, head=head,
                precision=precision, stage="semantic" if variant == "oneshot" else "obstacle",
                steps=args.warmup + args.steps, batch_size=args.batch, ckpt_every=10**6, val_every=10**6, device="cpu")
            train(cfg, tick)
            timed = times[args.warmup:]
            sec = (timed[-1] - timed[0]) / (len(timed) - 1)
            results.append({"arch": arch, "head": head, "precision": precision, "variant": variant,
                            "seconds_per_step": round(sec, 4), "samples_per_s": round(args.batch / sec, 2)})
            print(json.dumps(results[-1]), file=sys.stderr, flush=True)  # progress; stdout is one document
    from plmd_cli.core.provenance import cpu_model

    print(json.dumps({"benchmark": "train_speed", "cpu_model": cpu_model(), "resolution": args.resolution,
                      "batch": args.batch, "threads": args.threads, "cpu_bf16": cpu_supports_bf16(),
                      "skipped": skipped, "results": results}, indent=2))


if __name__ == "__main__":
    main()
