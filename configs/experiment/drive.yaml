# @package _global_
# The paper's DRIVE: SAC with the shared RAE encoder, dynamic attention fusion, anticipation and fixation
# supervision (the defaults of train.yaml, named so that a sweep can list it beside the ablations).
# The paper's rows share its fixation supervision I[t > t_a] (env.fixation_supervision: paper; the synthetic
# data's fixations are dense, every frame of every clip, which the paper's reward and loss never see), the clip
# end as a terminal step (agent.clip_end: terminal, the default) and collect: auto (the default).
defaults:
  - override /agent: sac_rae
env:
  fusion: dynamic
  fixation_supervision: paper
