# The DashCam environment (schema: drive.env.EnvConfig). Defaults follow the paper; quirks are switches.
fusion: dynamic          # dynamic (rho = min(score, fusion_margin)) | static (fixed rho) | bottom_up
rho: 0.97                # static fusion weight (the released sac_ae_mlnet config)
fusion_margin: 0.5
state_norm: true         # L2-normalise each half of the state
foveation_sigma: null    # pixels; null = min(H, W) / 6
foveation_levels: 5
pyramid_filters: project     # project | reference (TorchFovea's blur + bilinear down/up-sampling)
foveation_weights: analytic  # analytic (Gaussian centred on the fixation) | reference (TorchFovea's cropped bank)
input_norm: imagenet     # imagenet (the network's own) | dataset (dataset_mean/std, as the reference RL env, B24)
dataset_mean: [0.218, 0.220, 0.209]  # DADA-2000 RGB statistics of [0, 1] frames (the reference's)
dataset_std: [0.277, 0.280, 0.277]
score_threshold: 0.5     # alarm when score >= threshold
strict_threshold: false  # true: score > threshold, as the reference reward
negative_reward: constant  # constant | reference (negatives never earn the anticipation reward)
negative_weight: 0.25
earliness_horizon: null  # seconds: the earliness weight over the last H s before the accident; null = the paper's
fixation_reward: true
fixation_source: policy  # policy | human | hazard_oracle | road_ahead | random_walk (where the next frame is foveated)
fixation_walk_step: 0.05 # random_walk: std of a step, fraction of the picture's width and height
fixation_seed: null      # random_walk: its seed; null = the env's reset seed (0 if never seeded)
fixation_scale: 10.0
anticipation_weight: 1.0
fixation_weight: 1.0
information_weight: 0.0 # the information reward max(-1, 1 + log2 p(label | score)); 0 leaves it out
last_step_reward: true   # false: the action on a clip's last frame earns 0, as the reference
cache_memory_mb: 1024    # bottom-up maps and features of recent clips; 0 disables
cache_dir: null          # optional on-disk cache (keyed by model and clip content; drive-cache build fills it)
channels_last: true      # NHWC memory for the saliency network: faster convolutions, maps equal to ~1e-4
autocast_bf16: false     # bfloat16 autocast of the saliency network (CUDA only)
compile: false           # torch.compile the saliency network (eager, with a warning, if it fails)
