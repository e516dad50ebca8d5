# @package _global_
# DRIVE+ with the fixation taught by what the view is worth (beyond the paper): experiment=drive_plus with
# agent.fixation_target: view, so the fixation loss pulls the fixation head, at every step with a next frame,
# towards the candidate view (its own point, the road ahead, the next frame's three bottom-up peaks) whose score
# the accident head reads with the lowest anticipation loss, instead of towards the drivers' gaze after the
# accident. No critic sits between the view and the fixation. A candidate of the visual-explanation benchmark
# (docs/benchmarks.md, "Making the fixation earn its keep").
defaults:
  - drive_plus
agent:
  fixation_target: view
