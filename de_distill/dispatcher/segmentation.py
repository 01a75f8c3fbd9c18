"""Segmentation backends: binary masks of named objects per camera, behind one interface."""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping, Sequence

import cv2
import numpy as np

from de_distill.sim.scene import GRIPPER_LABEL, Scene

Masks = dict[str, np.ndarray]
"""Per camera, a bool array (n_queries, H, W): one mask per queried object."""
Foreground = dict[str, np.ndarray]
"""Per camera, uint8 (H, W): 0 on the background (basket, ground, anything behind), one
label per object and ``GRIPPER_LABEL`` on the gripper or anything else in front of it."""


class Segmenter(abc.ABC):
    """Finds the queried objects in camera images."""

    name: str = "segmenter"

    @abc.abstractmethod
    def segment(
        self,
        images: Mapping[str, np.ndarray],
        queries: Sequence[str],
        physics: np.ndarray | None = None,
    ) -> Masks:
        """Masks of ``queries`` in each RGB image (uint8, (H, W, 3)); ``physics`` if known."""

    def segment_foreground(self, images: Mapping[str, np.ndarray], queries: Sequence[str],
                           physics: np.ndarray | None = None) -> tuple[Masks, Foreground]:
        """``segment``'s masks and the foreground maps of the same images."""
        raise ValueError(f"the {self.name} backend cannot tell the foreground from the "
                         "background; use --edges canny, or the sim or color backend")


SEGMENTERS: dict[str, Callable[..., Segmenter]] = {}
"""Segmentation backends by name."""


def register_segmenter(name: str) -> Callable[[Callable[..., Segmenter]], Callable[..., Segmenter]]:
    """Class decorator: make a backend available as ``--backend NAME``."""

    def decorate(factory: Callable[..., Segmenter]) -> Callable[..., Segmenter]:
        SEGMENTERS[name] = factory
        return factory

    return decorate


def make_segmenter(name: str, **kwargs) -> Segmenter:
    factory = SEGMENTERS.get(name)
    if factory is None:
        raise ValueError(f"unknown segmentation backend {name!r}; choose from "
                         f"{', '.join(sorted(SEGMENTERS))}")
    return factory(**kwargs)


HUE_RANGES: dict[str, tuple[int, int]] = {
    "red": (-8, 8),
    "yellow": (20, 35),
    "green": (40, 85),
    "blue": (100, 130),
    "magenta": (140, 165),
}
"""OpenCV hue interval (0-180) of each object colour; red's wraps around 0."""
_HUE_SHIFT = 10
# Shifting every hue by _HUE_SHIFT makes each interval contiguous: one inRange per colour.
_SHIFT_LUT = np.stack([(np.arange(256) + _HUE_SHIFT) % 180, np.arange(256), np.arange(256)],
                      axis=-1).astype(np.uint8)[None]
_ZERO_TO_GRIPPER = np.arange(256, dtype=np.uint8)
_ZERO_TO_GRIPPER[0] = GRIPPER_LABEL
_HUE_LABEL = np.zeros(256, dtype=np.uint8)  # shifted hue -> 1 + index in HUE_RANGES, or 0
for _k, (_lo, _hi) in enumerate(HUE_RANGES.values()):
    _HUE_LABEL[_lo + _HUE_SHIFT: _hi + _HUE_SHIFT + 1] = _k + 1


@register_segmenter("color")
class ColorSegmenter(Segmenter):
    """HSV thresholds: saturated pixels whose hue falls in the colour's interval.

    Works on any recorded RGB (shading changes value, not hue; lossy video blurs edges only).
    """

    name = "color"

    def __init__(self, min_saturation: int = 120, min_value: int = 40,
                 median_filter: int = 3, empty: Mapping[str, np.ndarray] | None = None,
                 foreground_threshold: int = 25) -> None:
        self.min_saturation = min_saturation
        """Pixels less saturated than this (grey basket, dark gripper) are background."""
        self.min_value = min_value
        """Pixels darker than this are background."""
        self.median_filter = median_filter
        """Odd side of the median filter smoothing each mask (0: none); it removes the
        fringe that 4:2:0 video smears around coloured objects."""
        self.empty = dict(empty) if empty is not None else None
        """Per camera, an RGB image of the empty workspace (``Scene.render_empty``, or
        ``estimate_empty`` over a dataset): with it, only pixels that differ from it are
        foreground, and object masks are confined to the foreground, so no wall or floor
        of an object's colour becomes the object."""
        self.foreground_threshold = foreground_threshold
        """A pixel is foreground when a channel differs from the empty image by more (lossy
        video needs more: its noise is foreground too)."""

    def _majority(self, mask: np.ndarray) -> np.ndarray:
        """Median filter of a 0/255 mask (the majority vote of each window), as bool."""
        if not self.median_filter:
            return mask > 0
        n = self.median_filter
        votes = cv2.boxFilter(mask // 255, -1, (n, n), normalize=False,
                              borderType=cv2.BORDER_REPLICATE)
        return votes > (n * n) // 2

    def _hue_masks(self, hsv: np.ndarray, colours: Sequence[str],
                   foreground: np.ndarray | None = None) -> np.ndarray:
        """Object masks: pixels of each colour (inside ``foreground`` if given)."""
        masks = np.zeros((len(colours), *hsv.shape[:2]), dtype=bool)
        for k, q in enumerate(colours):
            lo, hi = HUE_RANGES[q]
            mask = self._majority(cv2.inRange(
                hsv, (lo + _HUE_SHIFT, self.min_saturation, self.min_value),
                (hi + _HUE_SHIFT, 255, 255)))
            masks[k] = mask if foreground is None else mask & foreground
        return masks

    def _hue_labels(self, hsv: np.ndarray) -> np.ndarray:
        """uint8 (H, W): k+1 where the pixel has the k-th colour of ``HUE_RANGES``, else 0
        (one look-up and one ``median_filter`` median instead of a mask per colour)."""
        colourful = cv2.inRange(hsv, (0, self.min_saturation, self.min_value), (255, 255, 255))
        labels = cv2.LUT(np.ascontiguousarray(hsv[..., 0]), _HUE_LABEL)
        labels = cv2.bitwise_and(labels, labels, mask=colourful)
        return cv2.medianBlur(labels, self.median_filter) if self.median_filter else labels

    def _foreground_mask(self, cam: str, rgb: np.ndarray) -> np.ndarray:
        if self.empty is None or cam not in self.empty:
            raise ValueError(f"the color backend needs an image of the empty workspace for "
                             f"camera {cam!r} to tell the foreground from the background")
        diff = cv2.absdiff(np.ascontiguousarray(rgb), np.ascontiguousarray(self.empty[cam]))
        t = self.foreground_threshold
        return self._majority(255 - cv2.inRange(diff, (0, 0, 0), (t, t, t)))  # any channel > t

    def _check(self, queries: Sequence[str]) -> None:
        for q in queries:
            if q not in HUE_RANGES:
                raise ValueError(f"colour backend knows {', '.join(HUE_RANGES)}, not {q!r}")

    def segment(self, images, queries, physics=None) -> Masks:
        self._check(queries)
        out = {}
        for cam, rgb in images.items():
            front = None if self.empty is None else self._foreground_mask(cam, rgb)
            out[cam] = self._hue_masks(_hsv(rgb), queries, front)
        return out

    def segment_foreground(self, images, queries, physics=None) -> tuple[Masks, Foreground]:
        self._check(queries)
        masks, foreground = {}, {}
        classes = np.array([list(HUE_RANGES).index(q) + 1 for q in queries], np.uint8)
        for cam, rgb in images.items():
            front = self._foreground_mask(cam, rgb).view(np.uint8)
            # in front but of no object colour: the gripper (or anything unknown)
            labels = cv2.LUT(self._hue_labels(_hsv(rgb)), _ZERO_TO_GRIPPER)
            labels = cv2.bitwise_and(labels, labels, mask=front)
            masks[cam] = labels[None] == classes[:, None, None]
            foreground[cam] = labels
        return masks, foreground


def _hsv(rgb: np.ndarray) -> np.ndarray:
    """HSV with every hue shifted by ``_HUE_SHIFT`` (see ``_SHIFT_LUT``)."""
    return cv2.LUT(cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2HSV), _SHIFT_LUT)


def estimate_empty(frames: Sequence[np.ndarray]) -> np.ndarray:
    """The empty workspace as a fixed camera sees it: the per-pixel median of frames from
    many episodes (objects and gripper move between them; the background does not)."""
    return np.median(np.stack(frames), axis=0).astype(np.uint8)


@register_segmenter("sim")
class SimSegmenter(Segmenter):
    """Ground-truth masks rendered by MuJoCo from the recorded physics state."""

    name = "sim"

    def __init__(self, scene: Scene) -> None:
        self.scene = scene

    def segment(self, images, queries, physics=None) -> Masks:
        return self.segment_foreground(images, queries, physics)[0]

    def segment_foreground(self, images, queries, physics=None) -> tuple[Masks, Foreground]:
        if physics is None:
            raise ValueError("the sim backend needs the physics state of each frame; "
                             "use the color or owlvit backend for datasets without it")
        unknown = [q for q in queries if q not in self.scene.object_names]
        if unknown:
            raise ValueError(f"objects {unknown} are not in this scene "
                             f"({', '.join(self.scene.object_names)})")
        self.scene.set_state(physics)
        labels = self.scene.foreground(tuple(images))  # one render: masks and foreground
        ids = np.array([self.scene.object_names.index(q) + 1 for q in queries])
        return {cam: lab[None] == ids[:, None, None] for cam, lab in labels.items()}, labels


@register_segmenter("owlvit")
class OwlViTSegmenter(Segmenter):
    """Open-vocabulary masks: OWL-ViT / OWLv2 boxes for text queries, filled as masks.

    ``model`` is a local directory or a hub id holding both the model and its processor
    (``save_pretrained`` of each); nothing is downloaded when it is a directory.
    """

    name = "owlvit"

    def __init__(self, model: str, threshold: float = 0.1, prompt: str = "a {} object",
                 device: str = "cpu") -> None:
        from transformers import AutoModelForZeroShotObjectDetection, AutoProcessor

        try:
            self.processor = AutoProcessor.from_pretrained(model)
            self.model = AutoModelForZeroShotObjectDetection.from_pretrained(model).to(device)
        except OSError as exc:
            raise ValueError(
                f"cannot load OWL-ViT from {model!r} ({type(exc).__name__}); download it where "
                "there is network (e.g. `hf download google/owlvit-base-patch32 --local-dir "
                "DIR`) and pass the local DIR"
            ) from None
        self.model.eval()
        self.threshold = threshold
        """A box counts when its score is above this."""
        self.prompt = prompt
        """Text query template; ``{}`` is the object word."""
        self.device = device

    def segment(self, images, queries, physics=None) -> Masks:
        import torch
        from transformers.image_transforms import center_to_corners_format

        cams = list(images)
        texts = [[self.prompt.format(q) for q in queries]] * len(cams)
        inputs = self.processor(text=texts, images=[images[c] for c in cams],
                                return_tensors="pt", padding=True, truncation=True)
        with torch.no_grad():
            outputs = self.model(**inputs.to(self.device))
        # Each query takes its own best box (a box's top label alone would let one query
        # shadow another). Boxes are (cx, cy, w, h) relative to the (square) input image.
        scores = torch.sigmoid(outputs.logits)  # (cameras, boxes, queries)
        corners = center_to_corners_format(outputs.pred_boxes)  # (cameras, boxes, 4)
        out = {}
        for i, cam in enumerate(cams):
            h, w = images[cam].shape[:2]
            masks = np.zeros((len(queries), h, w), dtype=bool)
            for k in range(len(queries)):
                best = int(torch.argmax(scores[i, :, k]))
                if float(scores[i, best, k]) <= self.threshold:
                    continue
                x0, y0, x1, y1 = (corners[i, best] * torch.tensor([w, h, w, h])).round().int()
                masks[k, max(int(y0), 0): min(int(y1), h), max(int(x0), 0): min(int(x1), w)] = True
            out[cam] = masks
        return out
