"""Seams of a trained network on real unfolded panoramas, for each way of running it.

Unlabelled panoramas cannot give accuracy, but a 360 deg panorama rolled along its width is the same
scene: a network without seams predicts the same classes for it, rolled. For each setting (no
adaptation: the whole panorama as one zero-padded image; the paper's framework: 4 segments with
cross-segment padding, zero-padded decoder; and with the ring decoder) this prints the share of pixels
whose class survives a roll by half a segment and by one segment, and the same share near the seams
(the 32 columns either side of the rolled and of the original panorama's ends).

    python eval/benchmarks/segmentation_seam.py runs/race/swaftnet-seed0/last.pt [--width 1024]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import torch

from segmentation import checkpoint
from segmentation.datasets import IMAGE_SUFFIXES, read_rgb
from segmentation.train import to_tensor

REPO_ROOT = Path(__file__).resolve().parents[2]
PANORAMAS = REPO_ROOT.parent / "shared" / "data" / "pass_panoramas"
SETTINGS = (
    ("no adaptation", 1, False),
    ("4 segments, zero-padded decoder", 4, False),
    ("4 segments, ring", 4, True),
)
SEAM_COLUMNS = 32


def predict(network: torch.nn.Module, panorama: torch.Tensor) -> torch.Tensor:
    with torch.no_grad():
        return network(panorama).argmax(1)[0]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--panoramas", type=Path, default=PANORAMAS, help="folder of unfolded panoramas")
    parser.add_argument("--width", type=int, default=1024, help="panoramas resized to this width (x 128)")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    paths = sorted(p for p in args.panoramas.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not paths:
        sys.exit(f"{args.panoramas}: no panoramas")
    images = []
    for path in paths:
        rgb = read_rgb(path)
        height = round(rgb.shape[0] * args.width / rgb.shape[1] / 32) * 32
        images.append(to_tensor(cv2.resize(rgb, (args.width, height), interpolation=cv2.INTER_AREA))[None])
    print(f"{args.checkpoint}, {len(images)} panoramas at {args.width}x{images[0].shape[-2]}\n")
    print("| setting | roll 1/8: all | roll 1/8: seam | roll 1/4: all | roll 1/4: seam |")
    print("|---|---|---|---|---|")
    for label, segments, ring in SETTINGS:
        network = checkpoint.load(args.checkpoint, segments=segments, ring=ring).network.eval()
        cells = []
        for shift in (args.width // 8, args.width // 4):
            agree = seam = seam_total = total = 0
            for image in images:
                expected = predict(network, image).roll(shift, -1)
                same = predict(network, image.roll(shift, -1)) == expected
                # the two seams: the rolled input's ends, and where the original's ends lie after the roll
                near = torch.zeros(args.width, dtype=torch.bool)
                for start in (0, shift):
                    near[(torch.arange(-SEAM_COLUMNS, SEAM_COLUMNS) + start) % args.width] = True
                agree += same.sum().item()
                total += same.numel()
                seam += same[:, near].sum().item()
                seam_total += same[:, near].numel()
            cells += [f"{100 * agree / total:.1f}%", f"{100 * seam / seam_total:.1f}%"]
        print(f"| {label} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
