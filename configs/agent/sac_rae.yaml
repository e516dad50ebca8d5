# DRIVE's default agent (sac_ae_mlnet): SAC with a shared RAE state encoder. Schema: drive.agent.AgentConfig.
variant: sac_rae
layout: drive
hidden_size: 64
latent_dim: 64
recurrent: true
gamma: 0.99
tau: 0.005
lr: 3.0e-4
lr_alpha: 5.0e-5
alpha: 0.001
alpha_min: 1.0e-4
automatic_entropy_tuning: true
target_entropy: null      # -|A| = -3
batch_size: 64
updates_per_step: 4
actor_update_interval: 2
target_update_interval: 1
weight_decay: 1.0e-5
latent_lambda: 1.0e-4
beta_accident: 1.0
beta_fixation: 10.0
actor_rl_gradient: true   # false: the reference's detached actor loss (B2)
use_fixation: true        # false: no_fixation (drop the env's fixation reward too)
replay_size: 100000
buffer_device: cpu
buffer_memory_mb: 4096
