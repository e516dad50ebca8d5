# @package _global_
# The reference's actor (B2): the SAC term of the actor loss is detached, so only the supervised losses train
# the heads. Everything else as DRIVE, the paper's fixation supervision I[t > t_a] included (see drive.yaml).
# The log-std heads never learn here, so collect: auto collects the deterministic action plus small noise
# (agent.collect_noise) instead of sampling an untrained spread.
agent:
  actor_rl_gradient: false
env:
  fixation_supervision: paper
