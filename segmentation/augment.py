"""Training augmentation as in DS-PASS: geometry (crop of 0.5 to 1 of the image, a small affine, flip),
colour jitter of 0.1, blur and noise; `plain_augmentation` is the peer's recipe (a random crop at
scale 1 and a flip). An augmentation maps (RGB uint8 [H, W, 3], labels uint8 [H, W]) to the same pair
at the crop size [h, w]; pixels from outside the image are UNKNOWN in the labels.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from segmentation.classes import UNKNOWN


@dataclass(frozen=True)
class Augmentation:
    """How a training sample is varied (the defaults are DS-PASS's)."""

    crop_hw: tuple[int, int]
    """output size [h, w]"""
    crop_fraction: tuple[float, float] = (0.5, 1.0)
    """the crop covers this fraction of the largest window of the output's aspect ratio that fits"""
    rotation_deg: float = 5.0
    """small affine: rotation up to +-this"""
    shear: float = 0.05
    """small affine: shear up to +-this"""
    jitter: float = 0.1
    """brightness, contrast and saturation factors in 1 +- jitter"""
    blur_probability: float = 0.3
    """chance of a Gaussian blur with sigma 0.3 .. 1.5 px"""
    noise_probability: float = 0.3
    """chance of Gaussian noise with sigma up to 5 grey levels"""

    def __call__(self, image: np.ndarray, labels: np.ndarray, rng: np.random.Generator):
        image, labels = self._geometry(image, labels, rng)
        image = self._colour(image, rng)
        if rng.random() < self.blur_probability:
            image = cv2.GaussianBlur(image, (0, 0), rng.uniform(0.3, 1.5))
        if rng.random() < self.noise_probability:
            noise = rng.normal(0.0, rng.uniform(0.0, 5.0), image.shape)
            image = np.clip(image + noise, 0, 255).astype(np.uint8)
        return image, labels

    def _geometry(self, image, labels, rng):
        """One affine warp: a random window (fraction, position, rotation, shear, flip) onto the crop."""
        out_h, out_w = self.crop_hw
        height, width = labels.shape
        fit = min(height / out_h, width / out_w)  # source pixels per output pixel at fraction 1
        scale = fit * rng.uniform(*self.crop_fraction)
        window_w, window_h = out_w * scale, out_h * scale
        # in pixel-centre coordinates: the image spans -0.5 .. width - 0.5
        centre = (
            rng.uniform(window_w / 2, width - window_w / 2) - 0.5 if width > window_w else (width - 1) / 2,
            rng.uniform(window_h / 2, height - window_h / 2) - 0.5 if height > window_h else (height - 1) / 2,
        )
        angle = np.radians(rng.uniform(-self.rotation_deg, self.rotation_deg))
        shear = rng.uniform(-self.shear, self.shear)
        flip = -1.0 if rng.random() < 0.5 else 1.0
        cos, sin = np.cos(angle), np.sin(angle)
        # output pixel (x, y), centred -> source: rotation @ shear @ scale @ flip, then the window centre
        linear = (
            np.array([[cos, -sin], [sin, cos]]) @ np.array([[1.0, shear], [0.0, 1.0]]) @ np.diag([flip, 1.0])
        )
        linear *= scale
        offset = np.array(centre) - linear @ np.array([(out_w - 1) / 2, (out_h - 1) / 2])
        to_source = np.hstack([linear, offset[:, None]])
        flags = cv2.WARP_INVERSE_MAP
        warped = cv2.warpAffine(
            image,
            to_source,
            (out_w, out_h),
            flags=flags | cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REFLECT_101,
        )
        warped_labels = cv2.warpAffine(
            labels,
            to_source,
            (out_w, out_h),
            flags=flags | cv2.INTER_NEAREST,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=UNKNOWN,
        )
        return warped, warped_labels

    def _colour(self, image, rng):
        low, high = 1.0 - self.jitter, 1.0 + self.jitter
        pixels = image.astype(np.float32)
        grey = pixels.mean(axis=2, keepdims=True)
        pixels = grey + (pixels - grey) * rng.uniform(low, high)  # saturation
        pixels = pixels.mean() + (pixels - pixels.mean()) * rng.uniform(low, high)  # contrast
        pixels *= rng.uniform(low, high)  # brightness
        return np.clip(pixels, 0, 255).astype(np.uint8)


def plain_augmentation(crop_hw: tuple[int, int]) -> Augmentation:
    """The peer's recipe: a random crop at full scale and a horizontal flip, nothing else."""
    return Augmentation(
        crop_hw,
        crop_fraction=(1.0, 1.0),
        rotation_deg=0.0,
        shear=0.0,
        jitter=0.0,
        blur_probability=0.0,
        noise_probability=0.0,
    )
