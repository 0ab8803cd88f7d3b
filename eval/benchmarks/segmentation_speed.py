"""Inference speed of the networks alone: bf16, batch 1, images per second, all cases in one sitting.

Cases: SwaftNet on a 1024x256 panorama (4 segments with ring padding; one ring-padded strip, the
same arithmetic; no adaptation) and on a 480x360 image, the U-Net-R18 peer on both (one image, zero
padding), each in three variants: plain (NCHW), channels_last,
and channels_last with the batch norms folded into the convolutions; --compile adds torch.compile on
top of the last. The cases take turns, round after round, so that they share whatever else loads the
machine; the figure is the median rate over the rounds (the load average is printed).

    python eval/benchmarks/segmentation_speed.py --threads 1 --rounds 5
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import torch

from segmentation import models
from segmentation.fuse import fuse_batch_norms

NUM_CLASSES = 19
# (network, input W x H, segments, ring): SwaftNet on the 4:1 panorama with its adaptation (4 segments,
# ring), the same arithmetic as one ring-padded strip, and without adaptation; the rest on one image
CASES = (
    ("swaftnet", (1024, 256), 4, True),
    ("swaftnet", (1024, 256), 1, True),
    ("swaftnet", (1024, 256), 1, False),
    ("unet-r18", (1024, 256), 1, False),
    ("swaftnet", (480, 360), 1, False),
    ("unet-r18", (480, 360), 1, False),
)


def network_for(name: str, segments: int, ring: bool, variant: str) -> torch.nn.Module:
    torch.manual_seed(0)
    network = models.build(name, NUM_CLASSES, segments=segments, ring=ring).eval()
    if variant != "plain":
        network = network.to(memory_format=torch.channels_last)
    if variant in ("fused", "compiled"):
        fuse_batch_norms(network)
    if variant == "compiled":
        # static shapes: each case compiles for its own size (inductor failed on the dynamic-shape
        # recompile that the second size triggered)
        network = torch.compile(network, dynamic=False)
    return network


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--rounds", type=int, default=5, help="timed rounds per case (default 5)")
    parser.add_argument("--models", nargs="+", default=["swaftnet", "unet-r18"])
    parser.add_argument("--compile", action="store_true", help="also time torch.compile (slow to start)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    variants = ["plain", "channels_last", "fused"] + (["compiled"] if args.compile else [])
    cases = {}
    for name, size, segments, ring in CASES:
        if name not in args.models:
            continue
        for variant in variants:
            network = network_for(name, segments, ring, variant)
            layout = torch.contiguous_format if variant == "plain" else torch.channels_last
            image = torch.rand(1, 3, size[1], size[0]).contiguous(memory_format=layout)
            try:
                with torch.no_grad():
                    network(image)  # warm-up (and compilation)
            except torch._dynamo.exc.BackendCompilerFailed as error:
                case = f"{name} {size[0]}x{size[1]}, {segments} segment(s), ring={ring}"
                print(f"{case}: torch.compile failed ({error.inner_exception!r})")
                continue
            cases[name, size, segments, ring, variant] = (network, image, [])
    load_before = os.getloadavg()[0]
    with torch.no_grad():
        for _ in range(args.rounds):
            for network, image, seconds in cases.values():
                start = time.perf_counter()
                network(image)
                seconds.append(time.perf_counter() - start)
    print(
        f"bf16 autocast, batch 1, {args.threads} thread(s), median of {args.rounds} rounds; "
        f"load average {load_before:.2f} before, {os.getloadavg()[0]:.2f} after\n"
    )
    print("| network | input | " + " | ".join(f"{v} images/s" for v in variants) + " |")
    print("|---|---|" + "---|" * len(variants))
    for name, size, segments, ring in CASES:
        if name not in args.models:
            continue
        timings = [cases.get((name, size, segments, ring, v)) for v in variants]
        rates = [f"{1.0 / statistics.median(t[2]):.2f}" if t else "failed" for t in timings]
        setting = f"{segments} segment{'s' if segments > 1 else ''}, {'ring' if ring else 'zero padding'}"
        print(f"| {name} ({setting}) | {size[0]}x{size[1]} | " + " | ".join(rates) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
