# @package _global_
# DRIVE+ with the information reward (beyond the paper): experiment=drive_plus, and every step also pays
# max(-1, 1 + log2 p(label | score)) (env.information_weight, drive.env.rewards.information_reward). The score
# at a step is read from the view the previous fixation produced, so the reward pays a fixation for what the
# score learner could tell from where it looked, not for its distance to the drivers' gaze. A candidate of the
# visual-explanation benchmark (docs/benchmarks.md, "Making the fixation earn its keep").
defaults:
  - drive_plus
env:
  information_weight: 1.0
