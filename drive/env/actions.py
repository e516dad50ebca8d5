"""Actions of the DashCam environment: [accident score, fixation x, fixation y], each in [-1, 1].

The score is ``(a + 1) / 2``. A fixation action maps onto the *picture* inside the frame (the content box, which
excludes letterbox padding), as the reference's ``scales_to_point`` does (§2.6): x = -1..1 runs left to right,
y = -1..1 runs **bottom to top**, and the point is clamped to the last pixel of the box. For 480x640 letterboxed
DADA frames, (0, 0) -> (320, 240), (1, 1) -> (639, 107), (-1, -1) -> (0, 372).
"""

from __future__ import annotations

import torch

Box = tuple[int, int, int, int]  # (top, left, rows, cols) in frame pixels


def action_to_score(action: torch.Tensor) -> torch.Tensor:
    return (action + 1) / 2


def action_to_fixation(action_xy: torch.Tensor, box: torch.Tensor) -> torch.Tensor:
    """(B, 2) actions in [-1, 1] -> (B, 2) (x, y) pixels, given content boxes (B, 4) = (top, left, rows, cols)."""
    top, left, rows, cols = box.to(action_xy).unbind(dim=1)
    x = torch.minimum(cols / 2 * (1 + action_xy[:, 0]), cols - 1) + left
    y = torch.minimum(rows / 2 * (1 - action_xy[:, 1]), rows - 1) + top
    return torch.stack([x, y], dim=1)


def fixation_to_action(fixation: torch.Tensor, box: torch.Tensor) -> torch.Tensor:
    """The inverse of :func:`action_to_fixation` (up to its clamping): pixels -> actions in [-1, 1]."""
    top, left, rows, cols = box.to(fixation).unbind(dim=1)
    ax = (fixation[:, 0] - left) / (cols / 2) - 1
    ay = 1 - (fixation[:, 1] - top) / (rows / 2)
    return torch.stack([ax, ay], dim=1).clamp(-1, 1)
