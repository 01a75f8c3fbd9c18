import numpy as np
import pytest

from de_distill.dispatcher import REPRESENTATIONS, pack_view
from de_distill.dispatcher.filters import edge_filter, mask_filter, pointer_filter


def test_pointer_blob_at_centroid():
    mask = np.zeros((64, 64), dtype=bool)
    mask[10:21, 30:41] = True  # centroid (15, 35)
    blob = pointer_filter(mask)
    ys, xs = np.nonzero(blob)
    assert blob.dtype == np.uint8 and set(np.unique(blob)) == {0, 255}
    assert (ys.min(), ys.max(), xs.min(), xs.max()) == (13, 17, 33, 37)
    assert len(ys) == 25


def test_pointer_clipped_at_border_and_empty_when_invisible():
    mask = np.zeros((64, 64), dtype=bool)
    mask[0, 0] = True
    assert (pointer_filter(mask) > 0).sum() == 9
    assert pointer_filter(np.zeros((64, 64), dtype=bool)).sum() == 0


@pytest.mark.parametrize("method", ["canny", "sobel"])
def test_edges_outline_a_square(method):
    img = np.zeros((64, 64, 3), dtype=np.uint8)
    img[20:40, 20:40] = (200, 30, 30)
    edges = edge_filter(img, method)
    assert edges.dtype == np.uint8 and set(np.unique(edges)) == {0, 255}
    assert edges[30, 18:23].any() and not edges[30, 25:35].any() and not edges[5, 5]
    with pytest.raises(ValueError, match="canny, sobel"):
        edge_filter(img, "laplace")


def test_representations_shapes_and_channels():
    masks = np.zeros((2, 64, 64), dtype=bool)
    masks[0, 5:15, 5:15] = True
    masks[1, 40:50, 40:50] = True
    edges = np.full((64, 64), 255, dtype=np.uint8)
    for name in REPRESENTATIONS:
        view = pack_view(name, masks, edges)
        assert view.shape == (64, 64, 3) and view.dtype == np.uint8
        assert view[..., 2].any() == name.endswith("+edge")
        assert view[10, 10, 0] == 255 and view[45, 45, 1] == 255
    np.testing.assert_array_equal(pack_view("mask", masks, None)[..., 0], mask_filter(masks[0]))
    assert (pack_view("pointer", masks, None)[..., 0] > 0).sum() == 25
    with pytest.raises(ValueError, match="choose from mask\\+edge"):
        pack_view("rgb", masks, edges)


def test_silhouette_outlines_each_foreground_label():
    from de_distill.dispatcher.filters import silhouette_filter

    labels = np.zeros((10, 10), np.uint8)
    labels[2:6, 2:6] = 1  # an object
    labels[2:6, 6:8] = 255  # the gripper beside it
    edges = silhouette_filter(labels) > 0
    assert edges[2, 2] and edges[5, 3] and edges[3, 5] and edges[3, 6]  # borders and the seam
    assert not edges[3:5, 3:5].any() and not edges[labels == 0].any()
    rng = np.random.default_rng(0)
    for _ in range(50):  # the 4-neighbour definition, at the image border too
        lab = (rng.integers(0, 3, (12, 12)) * rng.integers(0, 2, (12, 12))).astype(np.uint8)
        p = np.pad(lab, 1, mode="edge")
        c = p[1:-1, 1:-1]
        ref = (c != p[:-2, 1:-1]) | (c != p[2:, 1:-1]) | (c != p[1:-1, :-2]) | (c != p[1:-1, 2:])
        np.testing.assert_array_equal(silhouette_filter(lab) > 0, ref & (lab > 0))
