"""IoU from a confusion matrix."""

import math

import torch

from segmentation.metrics import ConfusionMatrix


def test_iou_counts_and_ignores_unknown():
    matrix = ConfusionMatrix(3)
    labels = torch.tensor([[0, 0, 1, 1, 255, 2]])
    predicted = torch.tensor([[0, 1, 1, 1, 0, 1]])
    matrix.add(predicted, labels)
    iou = matrix.iou()
    assert iou[0] == 0.5  # 1 hit, union {0 true x2, 0 predicted x1} = 2
    assert math.isclose(iou[1], 2 / 4)  # hits 2; true 2, predicted 4 -> union 4
    assert iou[2] == 0.0
    assert math.isclose(matrix.mean_iou(), (0.5 + 0.5 + 0.0) / 3)
    assert math.isclose(matrix.pixel_accuracy(), 3 / 5)


def test_a_class_never_seen_is_left_out_of_the_mean():
    matrix = ConfusionMatrix(3)
    matrix.add(torch.tensor([0, 1]), torch.tensor([0, 1]))
    assert math.isnan(matrix.iou()[2])
    assert matrix.mean_iou() == 1.0
