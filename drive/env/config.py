"""Configuration of the DashCam environment (the schema of ``configs/env/*.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class EnvConfig:
    """Observation, reward and episode settings. Defaults follow the paper; reference quirks are switches."""

    fusion: str = "dynamic"
    """Attention fusion: "dynamic" (rho = min(score, fusion_margin), the paper's DAF), "static" (fixed rho) or
    "bottom_up" (no top-down pass)."""
    rho: float = 0.97
    """Top-down weight of static fusion (the released sac_ae_mlnet config uses 0.97)."""
    fusion_margin: float = 0.5
    """Upper bound of rho under dynamic fusion."""
    state_norm: bool = True
    """L2-normalise each half of the state."""
    foveation_sigma: float | None = None
    """Std of the foveal Gaussian in frame pixels; None = min(H, W) / 6."""
    foveation_levels: int = 5
    """Laplacian pyramid bands of the foveation."""
    pyramid_filters: str = "project"
    """Down/up-sampling of the foveation's Laplacian pyramid. "project": the 5x5 binomial blur (outer product of
    [1, 4, 6, 4, 1] / 16, reflect padding) keeping every second row and column (ceil(n / 2) pixels), and back up
    by zero insertion and the same blur times 4. "reference": the reference's TorchFovea operators (kornia 0.2.2
    PyrDown/PyrUp, spec section 3): the same blur then bilinear resampling by 0.5 (align_corners=False, the mean
    of each 2x2 block, floor(n / 2) pixels), and back up by bilinear resampling by 2 (align_corners=True) then
    the blur, without gain. Either reconstructs the frame exactly with unit weights; on uniform noise the two
    foveated frames differ by up to about 0.6% of the peak value (480x640 and 96x128 alike)."""
    foveation_weights: str = "analytic"
    """Band weights of the foveation. "analytic": a Gaussian of width ``foveation_sigma`` centred exactly on the
    fixation at every level. "reference": windows of the reference's precomputed (2H-1)x(2W-1) Gaussian and its
    down-sampled levels, cropped at truncated positions (spec section 3.1, B16), so at level i the peak sits
    0.5 to 1.5 times 2**i pixels right of and below the fixation. This is the larger part of the difference from the
    reference (about 1% of the peak value at 480x640, 4% at 96x128, on uniform noise); with both this and
    ``pyramid_filters: reference`` the foveated frame is the reference's to float rounding."""
    input_norm: str = "imagenet"
    """What the saliency network is fed. "imagenet": [0, 1] RGB standardised by the network with the ImageNet
    mean/std it was pretrained with. "dataset": standardised with ``dataset_mean``/``dataset_std`` instead, as the
    reference RL environment does (B24: it pretrains MLNet on ImageNet statistics but feeds it DADA-standardised
    frames); the whole letterboxed frame is standardised, so the black padding becomes about (-0.79, -0.79,
    -0.75) rather than 0, and the top-down pass foveates the standardised frame."""
    dataset_mean: list[float] = field(default_factory=lambda: [0.218, 0.220, 0.209])
    """Per-channel (RGB) mean of [0, 1] frames for ``input_norm: dataset``: DADA-2000's, from the reference
    (spec section 2.5)."""
    dataset_std: list[float] = field(default_factory=lambda: [0.277, 0.280, 0.277])
    """Per-channel (RGB) std of [0, 1] frames for ``input_norm: dataset``: DADA-2000's, from the reference."""
    score_threshold: float = 0.5
    """An accident is predicted when score >= threshold (the metrics' convention)."""
    strict_threshold: bool = False
    """Use score > threshold instead, as the reference reward does."""
    negative_reward: str = "constant"
    """Anticipation reward on negative clips: "constant" (each correct step earns ``negative_weight``) or
    "reference" (always 0, as the reference computes it: its earliness weight is 0 when toa < 0)."""
    negative_weight: float = 0.25
    """Per-step weight of a correct call on a negative clip; 0.25 is about the mean earliness weight of a
    positive clip whose accident comes 4 s in."""
    earliness_horizon: float | None = None
    """Seconds before the accident over which a positive's earliness weight w_t is normalised. None (the
    paper's): the whole clip before the accident, w_0 = 1, so an alarm on a clip's first frame earns the most,
    however far from the accident it is. H: w_t = expm1(toa - t) / expm1(min(H, toa)) for the last H seconds
    and 0 before, so the reward pays for alarms within H seconds of the accident, the earliest the most. On the
    bench preset (accident 6.4-7.2 s in, hazard onset 2-5 s before it) the paper's weight puts 97% of a
    positive's reward before the hazard has begun (the median clip): a label-blind policy that alarms at the
    start of every clip collects it."""
    fixation_reward: bool = True
    """Add the fixation reward exp(-fixation_scale * d^2) where a ground-truth fixation exists."""
    fixation_supervision: str = "dense"
    """Which steps the fixation reward and the fixation loss (through ``info["gt_fixation_mask"]``) cover.
    "dense": every step whose next frame has a ground-truth fixation (with synthetic data nearly every frame of
    every clip, negatives included). "paper": only where the paper's indicator I[t > t_a] holds as well (its
    sparse fixation reward r_F and the fixation term of J(phi_F)): t is the step (the reward's and the
    transition's index, as in the earliness weight w_t), t_a the clip's accident step ``toa``, strictly after
    it; negatives have no accident and get none. With toa = k, steps 0..k carry no fixation supervision and step
    k + 1 is the first that does (its target is the fixation of frame k + 2, the next frame, as always). The
    reference treats DADA-2000's non-zero fixations as the accident frames, so there the indicator largely
    restates the data's own mask; on dense synthetic masks it is what makes the supervision sparse. The paper's
    rows (experiment presets ``drive`` and ``ablation_*``) set "paper"."""
    fixation_source: str = "policy"
    """Where the environment foveates the next frame (:mod:`drive.env.fixation`). "policy" (the default, DRIVE's):
    at the agent's fixation action. The others replace that point and nothing else: the agent still outputs a
    fixation, and its fixation reward and loss are computed on its own action; ``info["fixation"]`` (what a score
    dump records as the run's fixations) is the point actually used, ``info["policy_fixation"]`` the agent's.
    Step t looks at frame k = min(t + 1, T - 1). "human": the drivers' ground-truth fixation of frame k (the one
    the fixation reward reads); where the frame has none the previous point, the road ahead before the first.
    "hazard_oracle": the centre of the hazard's box in frame k from its onset on (``Clip.meta["onset"]``; the
    previous point where it is not visible); the road ahead before the onset, on negatives and on clips without
    a hazard. "road_ahead": the centre of the picture at every step, where the synthetic drivers look when nothing
    draws their eyes. "random_walk": from the road ahead, Gaussian steps of std ``fixation_walk_step``, clipped to
    the picture, seeded by ``fixation_seed``. "salient_peak": the highest peak of frame k's bottom-up saliency map
    (the env's own, no ground truth). "human" and "hazard_oracle" are privileged: they read the ground
    truth of the frame about to be seen, which no real test clip has (not available on real data); a clip without
    it (no fixations; no boxes or events: real data) is refused before its saliency pass, never played with a
    fallback."""
    fixation_walk_step: float = 0.05
    """Std of each step of the "random_walk" fixation source, as a fraction of the picture's width (x) and height
    (y): after n steps the walk has spread about 0.05 * sqrt(n) of the picture (before clipping)."""
    fixation_seed: int | None = None
    """Seed of the "random_walk" source; a clip's walk depends only on it and the clip's id. None: the seed of
    the environment's last ``reset(seed=...)`` (training passes the run's seed), 0 for an environment never
    seeded (the evaluation's, :func:`drive.inference.episodes.play_dataset`); set it to vary the evaluated walk."""
    fixation_scale: float = 10.0
    """Sharpness of the fixation reward; d is measured in coordinates normalised by the frame size."""
    anticipation_weight: float = 1.0
    fixation_weight: float = 1.0
    information_weight: float = 0.0
    """Weight of the information reward (beyond the paper; 0, the default, leaves it out):
    :func:`drive.env.rewards.information_reward` of the step's accident score, ``max(-1, 1 + log2 p(label))``,
    on every step of every clip. It pays the previous fixation for how well the score learner reads the label
    from the view it produced, rather than for the distance to the drivers' gaze (``experiment=drive_plus_info``)."""
    last_step_reward: bool = True
    """Reward the action taken on a clip's last frame. The reference pays 0 for it, both terms (its step returns
    zeros once ``cur_step`` reaches ``max_steps - 1``, having no next frame to compare the fixation with); here it
    otherwise earns the anticipation reward and a fixation reward against that last frame's ground truth."""
    cache_memory_mb: float = 1024.0
    """Memory for bottom-up maps and features of recently seen clips (0 disables the cache)."""
    band_cache_memory_mb: float = 0.0
    """Memory for the foveation's Laplacian pyramids of recently seen clips (0, the default, disables it). With
    it, each clip's frames are split into bands once, when the clip is loaded, and a step's foveation is only the
    weighted collapse at the fixation: the same states, bit for bit. A clip takes 6.33 bytes per value of its
    frames (T x H x W x 3 values): the float32 bands and residual, 4/3 of the frame's values (1.3330 at 480x640,
    a little more for odd sizes), and the uint8 frames, to recognise each one; so 7.9 MB for a 12-frame 120x288
    clip, 0.88 GB for a 150-frame 480x640 one. The bound is never exceeded: the least recently used clips make
    room, and a clip that does not fit alone is foveated from scratch at each step. Give it room for at least
    the clips stepped together (``train.env_batch``), or clips evict each other before they are replayed."""
    cache_dir: str | None = None
    """Optional folder for an on-disk cache of bottom-up results, keyed by model and clip content, one checksummed
    file per clip (see :class:`drive.vision.attention.BottomUpCache`); ``drive-cache build`` fills it ahead."""
    channels_last: bool = True
    """Run the saliency network on channels-last (NHWC) memory: faster convolutions, the same maps to ~1e-4."""
    autocast_bf16: bool = False
    """Run the saliency network under bfloat16 autocast (CUDA only: the preflight refuses it on the CPU)."""
    compile: bool = False
    """Run the saliency network through ``torch.compile``, falling back to eager with a warning if it fails."""
