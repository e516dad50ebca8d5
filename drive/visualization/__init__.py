"""Figures and overlay videos of DRIVE's attention, from recorded episodes (``drive.inference.attention_record``).

Everything here only reads arrays: frames are RGB uint8, maps are in [0, 1] at any resolution (resized to the
frame), points are (x, y) pixels of the frame.
"""

from .figures import attention_grid, fixation_trajectory, intervention_plot, overlay, score_curve, write_overlay_video

__all__ = ["attention_grid", "fixation_trajectory", "intervention_plot", "overlay", "score_curve",
           "write_overlay_video"]
