"""The dispatcher's filters: mask, edge and pointer images (uint8, 0 or 255)."""

from __future__ import annotations

import cv2
import numpy as np

POINTER_SIZE = 5
"""Side of the pointer blob (pixels)."""
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
EDGE_METHODS = ("canny", "sobel", "silhouette")
"""How the edge channel is made: ``canny`` / ``sobel`` of the whole image (texture and
background included), or ``silhouette``: the outlines of the foreground (objects, gripper)
from the segmenter, which no background can change."""

AUTO_EDGES = "auto"
"""What ``de-distill render --edges`` also takes: silhouette where the backend can tell the
foreground from the background, canny elsewhere."""


def check_edge_method(name: str) -> str:
    if name not in EDGE_METHODS:
        raise ValueError(f"unknown --edges {name!r}; choose from {', '.join(EDGE_METHODS)}")
    return name


def mask_filter(mask: np.ndarray) -> np.ndarray:
    """Binary object mask as uint8 0/255."""
    return mask.astype(np.uint8) * 255


def edge_filter(rgb: np.ndarray, method: str = "canny") -> np.ndarray:
    """Edge map of the whole image, uint8 0/255 (``canny`` or thresholded ``sobel``)."""
    gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    if method == "canny":
        return cv2.Canny(gray, 50, 150)
    if method == "sobel":
        gx = cv2.Sobel(gray, cv2.CV_16S, 1, 0, ksize=3)
        gy = cv2.Sobel(gray, cv2.CV_16S, 0, 1, ksize=3)
        magnitude = cv2.addWeighted(cv2.convertScaleAbs(gx), 0.5, cv2.convertScaleAbs(gy), 0.5, 0)
        return (magnitude >= 40).astype(np.uint8) * 255
    raise ValueError(f"unknown edge method {method!r} for an image; choose from canny, sobel "
                     "(silhouette edges come from the segmenter's foreground)")


def silhouette_filter(labels: np.ndarray) -> np.ndarray:
    """Outlines of a foreground map (uint8 (H, W), 0 background, one label per thing):
    0/255, on every foreground pixel with a 4-neighbour of another label."""
    # a neighbour differs <=> max != min over the pixel and its 4 neighbours
    spread = cv2.morphologyEx(labels, cv2.MORPH_GRADIENT, _CROSS)
    return cv2.compare(cv2.min(spread, labels), 0, cv2.CMP_GT)  # both > 0


def pointer_filter(mask: np.ndarray) -> np.ndarray:
    """A 5x5 blob at the mask's centroid; all zero when the object is not visible."""
    out = np.zeros(mask.shape, dtype=np.uint8)
    ys, xs = np.nonzero(mask)
    if len(ys) == 0:
        return out
    cy, cx = int(round(ys.mean())), int(round(xs.mean()))
    r = POINTER_SIZE // 2
    out[max(cy - r, 0): cy + r + 1, max(cx - r, 0): cx + r + 1] = 255
    return out
