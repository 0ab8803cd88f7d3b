"""Confusion matrix and intersection over union; label ids >= K (UNKNOWN = 255 among them) are ignored."""

from __future__ import annotations

import numpy as np
import torch


class ConfusionMatrix:
    """Counts [K, K] of (true class, predicted class) over every labelled pixel seen."""

    def __init__(self, num_classes: int):
        self.counts = np.zeros((num_classes, num_classes), np.int64)

    def add(self, predicted: torch.Tensor, labels: torch.Tensor) -> None:
        """predicted, labels: class ids [B, H, W]; pixels labelled UNKNOWN (or beyond K) do not count."""
        k = self.counts.shape[0]
        truth = labels.reshape(-1).to(torch.int64)
        known = truth < k
        pairs = truth[known] * k + predicted.reshape(-1).to(torch.int64)[known]
        self.counts += torch.bincount(pairs, minlength=k * k).reshape(k, k).numpy()

    def iou(self) -> np.ndarray:
        """Per-class IoU [K]; NaN for a class neither labelled nor predicted."""
        hits = np.diag(self.counts).astype(np.float64)
        union = self.counts.sum(0) + self.counts.sum(1) - hits
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(union > 0, hits / union, np.nan)

    def mean_iou(self) -> float:
        """Mean of the per-class IoU over the classes labelled or predicted."""
        return float(np.nanmean(self.iou()))

    def pixel_accuracy(self) -> float:
        return float(np.diag(self.counts).sum() / max(1, self.counts.sum()))
