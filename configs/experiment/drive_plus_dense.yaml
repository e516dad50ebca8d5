# @package _global_
# DRIVE+ with fixation supervision on every annotated frame (beyond the paper): experiment=drive_plus with
# env.fixation_supervision: dense, so the fixation loss and the fixation reward cover every step whose next frame
# has a drivers' fixation, rather than only the steps after the accident (the paper's I[t > t_a], where nothing is
# scored). A candidate of the visual-explanation benchmark (docs/benchmarks.md, "Making the fixation earn its keep").
defaults:
  - drive_plus
env:
  fixation_supervision: dense
