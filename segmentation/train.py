"""Train a segmentation network: `python -m segmentation.train OUT_DIR --train camvid:PATH --val camvid:PATH`.

The run folder OUT_DIR receives last.pt (a `segmentation.checkpoint` with what --resume needs),
history.csv (one line per validation) and metrics.json (the last validation's per-class IoU).
`add_arguments` and `main` are the whole interface, so another CLI can offer the same options.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from segmentation import checkpoint, models
from segmentation.augment import Augmentation, plain_augmentation
from segmentation.classes import UNKNOWN, load_table
from segmentation.datasets import LAYOUTS, Sample, load_sample, open_source
from segmentation.errors import SegmentationError
from segmentation.metrics import ConfusionMatrix

EXAMPLES = """examples:
  python -m segmentation.train runs/camvid-swaftnet --classes camvid \\
      --train camvid:../shared/data/camvid --val camvid:../shared/data/camvid --max-minutes 15 --threads 1
  python -m segmentation.train runs/camvid-swaftnet --resume --max-minutes 15   # continue that run
  python -m segmentation.train runs/sim --classes sequences/classes.yaml --train sim:runs/car \\
      --train cityscapes:data/cityscapes --val sim:runs/car-val --epochs 30"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The training options (for `python -m segmentation.train` and any CLI that wires it up)."""
    parser.epilog = EXAMPLES
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument(
        "out_dir", type=Path, metavar="OUT_DIR", help="run folder (last.pt, history.csv, ...)"
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in OUT_DIR from its last.pt (network, classes, optimizer, "
        "schedule and data sources come from there; a new budget may be given)",
    )
    parser.add_argument(
        "--model", default="swaftnet", choices=models.names(), help="network (default swaftnet)"
    )
    parser.add_argument(
        "--classes",
        default="camvid",
        help="the class table the network predicts: camvid, cityscapes, or a YAML file with "
        "a classes: list such as sequences/classes.yaml (default camvid)",
    )
    source_help = f"LAYOUT:PATH, LAYOUT one of {', '.join(LAYOUTS)}; repeat to mix sources"
    parser.add_argument(
        "--train", action="append", default=[], metavar="SOURCE", help=f"training data: {source_help}"
    )
    parser.add_argument(
        "--val", action="append", default=[], metavar="SOURCE", help=f"validation data: {source_help}"
    )
    parser.add_argument(
        "--segments", type=int, default=1, help="panoramic segments while training (default 1: plain images)"
    )
    parser.add_argument(
        "--ring", action="store_true", help="train on panoramas as rings (see the model card)"
    )
    parser.add_argument("--crop", default="480x352", metavar="WxH", help="training crop (default 480x352)")
    parser.add_argument(
        "--augment",
        default="dspass",
        choices=("dspass", "plain"),
        help="dspass: crop 0.5-1, small affine, flip, colour, blur, noise; plain: crop + flip",
    )
    parser.add_argument("--batch", type=int, default=8, help="images per step (default 8)")
    parser.add_argument("--lr", type=float, default=1e-3, help="AdamW peak learning rate (default 1e-3)")
    parser.add_argument("--weight-decay", type=float, default=1e-4, help="AdamW weight decay (default 1e-4)")
    parser.add_argument(
        "--schedule",
        default="cosine",
        choices=("cosine", "poly"),
        help="learning-rate decay over the run (default cosine; poly = power 0.9)",
    )
    parser.add_argument(
        "--epochs",
        type=float,
        default=None,
        help="stop at this many epochs in all (a resumed run counts the earlier ones)",
    )
    parser.add_argument("--steps", type=int, default=None, help="stop after this many steps in this run")
    parser.add_argument(
        "--max-minutes",
        type=float,
        default=None,
        help="stop after this many minutes of training in this run (validation not counted)",
    )
    parser.add_argument(
        "--val-every",
        type=float,
        default=None,
        metavar="EPOCHS",
        help="validate every this many epochs (always at the end)",
    )
    parser.add_argument(
        "--checkpoint-minutes",
        type=float,
        default=5.0,
        help="write last.pt at least this often (default 5; always at the end)",
    )
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    parser.add_argument(
        "--workers", type=int, default=0, help="data loading processes (default 0: in this one)"
    )
    parser.add_argument("--seed", type=int, default=0, help="weights, data order and augmentation seed")
    parser.add_argument("--no-bf16", action="store_true", help="train in float32 (default: bf16 autocast)")
    parser.add_argument(
        "--channels-last", action="store_true", help="NHWC memory layout (often quicker on the CPU)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


@dataclass
class Plan:
    """When the run stops and how far along the learning-rate schedule it is."""

    steps_per_epoch: int
    total_steps: int | None
    budget_s: float | None

    def progress(self, step: int, elapsed_s: float) -> float:
        """Fraction 0..1 of the run done: the furthest of the step and time limits."""
        fractions = [0.0]
        if self.total_steps:
            fractions.append(step / self.total_steps)
        if self.budget_s:
            fractions.append(elapsed_s / self.budget_s)
        return min(1.0, max(fractions))


def learning_rate(peak: float, schedule: str, progress: float) -> float:
    if schedule == "cosine":
        return 1e-6 + (peak - 1e-6) * 0.5 * (1.0 + math.cos(math.pi * progress))
    return peak * (1.0 - progress) ** 0.9


class TrainingSet(torch.utils.data.Dataset):
    """Augmented crops: item i of epoch e -> (RGB float [3, h, w] in [0, 1], labels int64 [h, w]),
    varied by a generator seeded with (seed, epoch, i), so a resumed run sees what it would have."""

    def __init__(self, samples: list[Sample], augmentation: Augmentation, seed: int):
        self.samples, self.augmentation, self.seed, self.epoch = samples, augmentation, seed, 0

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, index: int):
        image, labels = load_sample(self.samples[index])
        rng = np.random.default_rng((self.seed, self.epoch, index))
        image, labels = self.augmentation(image, labels, rng)
        return to_tensor(image), torch.from_numpy(labels.astype(np.int64))


def to_tensor(image: np.ndarray) -> torch.Tensor:
    """uint8 [H, W, 3] -> float [3, H, W] in [0, 1]."""
    return torch.from_numpy(image).permute(2, 0, 1).float().div_(255.0)


def evaluate(
    network: models.SegmentationNetwork, samples: list[Sample], num_classes: int, progress: bool = False
) -> ConfusionMatrix:
    """Confusion matrix of `network` over whole images, one at a time."""
    matrix = ConfusionMatrix(num_classes)
    was_training = network.training
    network.eval()
    with torch.no_grad():
        for sample in tqdm(samples, desc="validate", unit="img", disable=not progress, leave=False):
            image, labels = load_sample(sample)
            logits = network(to_tensor(image)[None])
            matrix.add(logits.argmax(1), torch.from_numpy(labels)[None])
    network.train(was_training)
    return matrix


def parse_size(text: str) -> tuple[int, int]:
    """'WxH' -> (h, w)."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise SegmentationError(f"--crop {text}: expected WxH, e.g. 480x352") from None
    return height, width


class Run:
    """One training run: its network, optimizer, data and counters (restored by --resume)."""

    def __init__(self, args: argparse.Namespace):
        self.out_dir: Path = args.out_dir
        state = self._resume_state(args) if args.resume else None
        if state is None:
            self._check_new(args)
            self.settings = {
                k: getattr(args, k)
                for k in (
                    "model",
                    "train",
                    "val",
                    "crop",
                    "augment",
                    "batch",
                    "lr",
                    "weight_decay",
                    "schedule",
                    "seed",
                    "segments",
                    "ring",
                )
            }
            self.settings["classes"] = str(args.classes)
            torch.manual_seed(args.seed)
            self.classes = load_table(args.classes)
            self.network = models.build(
                args.model, len(self.classes), segments=args.segments, ring=args.ring, bf16=not args.no_bf16
            )
            self.step = self.images = 0
            self.elapsed_s = 0.0
            self.budget_before_s = 0.0
        else:
            loaded, training = state
            self.network, self.classes, self.settings = loaded.network, loaded.classes, training["settings"]
            self.step, self.images, self.elapsed_s = (
                training["step"],
                training["images"],
                training["elapsed_s"],
            )
            self.budget_before_s = training["elapsed_s"]
        s = self.settings
        self.train_samples = [x for spec in s["train"] for x in open_source(spec, "train", self.classes)]
        self.val_samples = [x for spec in s["val"] for x in open_source(spec, "val", self.classes)]
        crop = parse_size(s["crop"])
        unit = models.STRIDE * s["segments"]
        if (s["segments"] > 1 or s["ring"]) and crop[1] % unit:
            raise SegmentationError(
                f"--crop {s['crop']}: with {s['segments']} segments the width must be a multiple of {unit}"
            )
        augmentation = Augmentation(crop) if s["augment"] == "dspass" else plain_augmentation(crop)
        self.dataset = TrainingSet(self.train_samples, augmentation, s["seed"])
        if len(self.dataset) < s["batch"]:
            raise SegmentationError(
                f"{s['train'][0]}: {len(self.dataset)} training images, fewer than a batch"
            )
        self.optimizer = torch.optim.AdamW(
            self.network.parameters(), lr=s["lr"], weight_decay=s["weight_decay"]
        )
        if state is not None:
            self.optimizer.load_state_dict(state[1]["optimizer"])

    def _check_new(self, args):
        if (self.out_dir / "last.pt").exists():
            raise SegmentationError(f"{self.out_dir}: holds a run already (add --resume to continue it)")
        if not args.train:
            raise SegmentationError("no training data: give --train LAYOUT:PATH")

    def _resume_state(self, args):
        loaded = checkpoint.load(self.out_dir / "last.pt")
        if loaded.training is None:
            raise SegmentationError(f"{self.out_dir / 'last.pt'}: holds no training state to resume")
        return loaded, loaded.training

    def save(self) -> None:
        training = {
            "settings": self.settings,
            "step": self.step,
            "images": self.images,
            "elapsed_s": self.elapsed_s,
            "optimizer": self.optimizer.state_dict(),
        }
        checkpoint.save(self.out_dir / "last.pt", self.network, self.classes, training)

    def train(self, plan: Plan, args: argparse.Namespace) -> None:
        """Steps until the plan's limits; validates every --val-every epochs and checkpoints."""
        s = self.settings
        batch = s["batch"]
        per_epoch = plan.steps_per_epoch
        last_save = time.perf_counter()
        self.network.train()
        layout = torch.channels_last if args.channels_last else torch.contiguous_format
        self.network.to(memory_format=layout)
        bar = tqdm(
            total=plan.total_steps,
            initial=self.step,
            unit="step",
            disable=args.no_progress,
            desc=f"train {s['model']}",
            dynamic_ncols=True,
            mininterval=5.0,
        )
        while plan.progress(self.step, self.elapsed_s) < 1.0:
            epoch, done_in_epoch = divmod(self.step, per_epoch)
            self.dataset.epoch = epoch
            order = np.random.default_rng((s["seed"], epoch)).permutation(len(self.dataset))
            indices = order[done_in_epoch * batch : per_epoch * batch].tolist()
            loader = torch.utils.data.DataLoader(
                self.dataset, batch_size=batch, sampler=indices, num_workers=args.workers, drop_last=True
            )
            start = time.perf_counter()
            for images, labels in loader:
                images = images.contiguous(memory_format=layout)
                lr = learning_rate(s["lr"], s["schedule"], plan.progress(self.step, self.elapsed_s))
                for group in self.optimizer.param_groups:
                    group["lr"] = lr
                loss = F.cross_entropy(self.network(images), labels, ignore_index=UNKNOWN)
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                self.optimizer.step()
                now = time.perf_counter()
                self.elapsed_s += now - start
                start = now
                self.step += 1
                self.images += len(images)
                bar.update(1)
                bar.set_postfix(
                    loss=f"{loss.item():.3f}", lr=f"{lr:.2e}", img_s=f"{self.images / self.elapsed_s:.2f}"
                )
                if now - last_save > 60.0 * args.checkpoint_minutes:
                    self.save()
                    last_save = time.perf_counter()
                    start += last_save - now
                if args.val_every and self.step % max(1, round(args.val_every * per_epoch)) == 0:
                    self.validate(args, final=False)
                    start = time.perf_counter()
                if plan.progress(self.step, self.elapsed_s) >= 1.0:
                    break
        bar.close()

    def validate(self, args: argparse.Namespace, final: bool) -> float | None:
        """Per-class IoU on the validation sources; a line of history.csv; metrics.json when final."""
        if not self.val_samples:
            return None
        matrix = evaluate(self.network, self.val_samples, len(self.classes), progress=not args.no_progress)
        row = {
            "step": self.step,
            "images": self.images,
            "epochs": round(self.images / len(self.dataset), 3),
            "train_minutes": round(self.elapsed_s / 60.0, 3),
            "mean_iou": round(matrix.mean_iou(), 5),
        }
        history = self.out_dir / "history.csv"
        new = not history.exists()
        with open(history, "a", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=list(row))
            if new:
                writer.writeheader()
            writer.writerow(row)
        if final:
            per_class = {
                name: None if math.isnan(v) else round(float(v), 5)
                for name, v in zip(self.classes.names, matrix.iou(), strict=True)
            }
            metrics = {
                **row,
                "pixel_accuracy": round(matrix.pixel_accuracy(), 5),
                "images_per_s": round(self.images / max(self.elapsed_s, 1e-9), 4),
                "iou": per_class,
                "settings": self.settings,
            }
            (self.out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        return matrix.mean_iou()


def make_plan(run: Run, args: argparse.Namespace) -> Plan:
    per_epoch = len(run.dataset) // run.settings["batch"]
    limits = [
        run.step + args.steps if args.steps else None,
        math.ceil(args.epochs * per_epoch) if args.epochs else None,
    ]
    known = [v for v in limits if v is not None]
    budget = run.budget_before_s + 60.0 * args.max_minutes if args.max_minutes else None
    if not known and budget is None:
        raise SegmentationError("give a limit: --max-minutes, --epochs or --steps")
    return Plan(per_epoch, min(known) if known else None, budget)


def main(args: argparse.Namespace) -> int:
    """Run a training from parsed arguments; returns the exit code (1 with a one-line message for bad
    input)."""
    if args.threads:
        torch.set_num_threads(args.threads)
    cv2.setNumThreads(1)  # the data loading must not compete with the network for the CPUs
    try:
        run = Run(args)
        args.out_dir.mkdir(parents=True, exist_ok=True)
        plan = make_plan(run, args)
        run.train(plan, args)
        run.save()
        mean_iou = run.validate(args, final=True)
    except SegmentationError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    rate = run.images / max(run.elapsed_s, 1e-9)
    summary = f"{run.step} steps, {run.images} images in {run.elapsed_s / 60:.1f} min ({rate:.2f} images/s)"
    if mean_iou is not None:
        summary += f", val mIoU {100 * mean_iou:.1f}%"
    print(f"{summary}; checkpoint {run.out_dir / 'last.pt'}")
    return 0


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m segmentation.train", description=__doc__.splitlines()[0])
    add_arguments(parser)
    return parser.parse_args(argv)


if __name__ == "__main__":
    sys.exit(main(parse_args()))
