"""Per-object features from a convolutional feature map: RoI-align by bilinear sampling.

``roi_align`` pools a box of the image into one vector: it samples the feature map bilinearly at the centres of
a ``cells`` x ``cells`` grid of bins covering the box (RoI-align with one sample per bin, He et al. 2017) and
averages them. It is written with :func:`torch.nn.functional.grid_sample` because torchvision's ``roi_align``
would need a torchvision build matched to the pinned torch, and the one pip finds requires a newer torch.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def roi_align(feature_map: torch.Tensor, boxes: torch.Tensor, image_size: tuple[int, int],
              cells: int = 2) -> torch.Tensor:
    """(B, C, h, w) features of images of ``image_size`` = (H, W) pixels and (B, N, 4) boxes (x1, y1, x2, y2)
    in those pixels -> (B, N, C), each box's mean over ``cells``^2 bilinear samples at its bin centres.

    The map is taken to cover the image exactly (pixel centres at (i + 0.5) / W of its width, as
    ``align_corners=False``); samples outside the map read zeros. A degenerate box samples its centre."""
    height, width = image_size
    b, n, _ = boxes.shape
    fractions = (torch.arange(cells, dtype=boxes.dtype, device=boxes.device) + 0.5) / cells
    x1, y1, x2, y2 = boxes.unbind(-1)
    # pixel coordinates use the centre of pixel (0, 0) as origin, so pixel x sits at (x + 0.5) / W of the width
    xs = x1[..., None] + (x2 - x1)[..., None] * fractions  # (B, N, cells)
    ys = y1[..., None] + (y2 - y1)[..., None] * fractions
    gx = (xs + 0.5) / width * 2 - 1
    gy = (ys + 0.5) / height * 2 - 1
    grid = torch.stack(torch.broadcast_tensors(gx[..., None, :], gy[..., :, None]), dim=-1)  # (B, N, cy, cx, 2)
    sampled = F.grid_sample(feature_map, grid.view(b, n * cells, cells, 2), mode="bilinear",
                            padding_mode="zeros", align_corners=False)  # (B, C, N * cells, cells)
    return sampled.view(b, -1, n, cells * cells).mean(-1).transpose(1, 2)


def frame_feature(feature_map: torch.Tensor) -> torch.Tensor:
    """(B, C, h, w) -> (B, C): the whole frame's feature, the map's spatial mean."""
    return feature_map.mean(dim=(2, 3))
