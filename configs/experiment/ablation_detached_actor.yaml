# @package _global_
# The reference's actor (B2): the SAC term of the actor loss is detached, so only the supervised losses train
# the heads. Everything else as DRIVE.
agent:
  actor_rl_gradient: false
