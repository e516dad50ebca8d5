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
post_accident_loss: true  # false: positives' frames at or after the accident leave the anticipation loss
beta_fixation: 10.0
actor_rl_gradient: true   # false: the reference's detached actor loss (B2)
use_fixation: true        # false: no_fixation (drop the env's fixation reward too)
replay_size: 100000
buffer_device: cpu
buffer_memory_mb: 4096
clip_end: terminal        # terminal | no_bootstrap_last | bootstrap: how a clip's last transition is stored.
                          # bootstrap (through a stand-in next state equal to the last) weighs the last reward
                          # 79.4 against 20.6 for the 23 others in V(s_0) (T 24, gamma 0.99); see AgentConfig
collect: auto             # auto | stochastic | deterministic | noisy: how training collects. auto: sampled where
                          # the log-std learns (SAC's actor gradient); deterministic for sl/sl_mlp; noisy under
                          # the detached actor (actor_rl_gradient: false)
collect_noise: 0.1        # std of the noisy collection, action units
fixation_target: drivers  # drivers | view: the fixation loss pulls towards the drivers' fixation (the paper's)
                          # or towards the candidate view the accident head reads best (see AgentConfig)
view_peaks: 3             # view: candidate peaks of the next frame's bottom-up map
