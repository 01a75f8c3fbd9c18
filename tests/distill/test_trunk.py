"""The student network's parts: the spatial softmax's keypoints and where they go."""

import torch

from de_distill.distill.trunk import SpatialSoftmax, StudentNet


def test_spatial_softmax_finds_a_bright_cell_x_then_y():
    points = SpatialSoftmax(1, 1)
    with torch.no_grad():
        points.maps.weight.fill_(1.0)
        points.maps.bias.zero_()
        points.log_temperature.fill_(torch.tensor(0.01).log())  # sharp: the argmax itself
    x = torch.zeros(2, 1, 16, 16)
    x[0, 0, 3, 12] = 1.0  # row 3, column 12
    x[1, 0, 15, 0] = 1.0  # bottom-left corner
    grid = torch.linspace(-1, 1, 16)
    expected = torch.tensor([[grid[12], grid[3]], [-1.0, 1.0]])
    assert torch.allclose(points(x), expected, atol=1e-4)


def test_spatial_softmax_is_the_mean_position_of_an_even_map():
    points = SpatialSoftmax(3, 4)
    assert torch.allclose(points(torch.zeros(5, 3, 8, 8)), torch.zeros(5, 8), atol=1e-6)


def test_keypoints_follow_each_cameras_embedding_and_move_with_the_object():
    torch.manual_seed(0)
    net = StudentNet(cameras=2, image_size=64, state_dim=8, channels=(8, 16, 32),
                     embedding_dim=8, hidden_dim=32, keypoints=4)
    with torch.no_grad():  # sharp maps, as training makes them: each follows its strongest cell
        net.keypoints.log_temperature.fill_(torch.tensor(0.01).log())
    images = torch.zeros(1, 2, 3, 64, 64)
    images[0, :, 0, 10:18, 10:18] = 1.0  # a square in the first channel of both cameras
    moved = images.clone()
    moved[0, 1] = torch.roll(images[0, 1], shifts=(0, 30), dims=(1, 2))  # camera 2 only
    a, b = net.embed(images), net.embed(moved)
    assert a.shape == (1, 2 * (8 + 8))
    assert torch.equal(a[:, :16], b[:, :16])  # camera 1's embedding and keypoints unchanged
    xs = slice(16 + 8, 16 + 12)  # camera 2's keypoints: x of each, then y
    assert (b[0, xs] - a[0, xs]).mean() > 0.2  # moved right, so the keypoints do
