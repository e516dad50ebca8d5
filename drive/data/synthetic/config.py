"""Knobs of the synthetic dashcam generator: the structured-config schema of ``configs/synth/*.yaml``."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class SplitCounts:
    """Number of clips per label in one split."""

    positives: int = 4
    negatives: int = 4


@dataclass
class DadaSmallOutput:
    """How the ``dada_small`` layout is written."""

    fps: float = 30.0
    """Frame rate of the written videos (the real data: 30)."""
    clip_frames: int = 150
    """Frames per list entry (start..end inclusive); the real data has 150 (5 s at 30 fps)."""
    aug_crops: int = 1
    """Extra list rows per video, each a temporal crop shifted by ``aug_shift`` frames (used with data_aug)."""
    aug_shift: int = 10
    """Frames between the starts of successive crops of one video."""
    splits: dict[str, SplitCounts] = field(default_factory=lambda: {
        "training": SplitCounts(4, 4), "validation": SplitCounts(2, 2), "testing": SplitCounts(2, 2)})


@dataclass
class DadOutput:
    """How the ``dad`` layout is written: DAD's fixed 100 frames at 20 fps, accident at frame 90."""

    splits: dict[str, SplitCounts] = field(default_factory=lambda: {
        "training": SplitCounts(2, 2), "testing": SplitCounts(2, 2)})


@dataclass
class CcdOutput:
    """How the ``ccd`` layout is written: CCD's 50 frames at 10 fps, the videos (``Crash-1500``, ``Normal``,
    ``Crash-1500.txt``), the split lists and the ``vgg16_features`` files (stand-in descriptors, see
    :mod:`.features`)."""

    splits: dict[str, SplitCounts] = field(default_factory=lambda: {
        "training": SplitCounts(2, 2), "testing": SplitCounts(1, 1)})


@dataclass
class A3dOutput:
    """How the ``a3d`` layout is written: UString's processed A3D, 100 frames at 20 fps: the ``vgg16_features``
    files (stand-in descriptors, see :mod:`.features`), the detection pickles and the frame labels; no videos."""

    splits: dict[str, SplitCounts] = field(default_factory=lambda: {
        "training": SplitCounts(2, 2), "testing": SplitCounts(1, 1)})


@dataclass
class SceneConfig:
    """What the scenes look like and how the road users behave."""

    size: tuple[int, int] = (120, 288)
    """(H, W) of the frames in pixels (DADA-2000-small is 330x792: same 2.4 aspect)."""
    hazard_lead_time: tuple[float, float] = (1.5, 3.0)
    """Seconds between the hazard turning onto its collision course and the collision (uniform range)."""
    toa_position: tuple[float, float] = (0.6, 0.85)
    """Where the collision falls within a positive clip, as a fraction of its length."""
    vehicles: tuple[int, int] = (2, 5)
    """Ordinary road users per clip (inclusive range), besides the hazard or near miss."""
    pedestrians: bool = True
    """Pedestrians on the sidewalks (and as one kind of hazard)."""
    near_miss_rate: float = 0.7
    """Probability that a clip contains a near miss: a road user that heads for the ego and turns away."""
    oncoming_rate: float = 0.6
    """Probability that a clip contains oncoming vehicles passing close by (approaching distractors)."""
    noise: float = 3.0
    """Std of Gaussian sensor noise, in 0..255 intensity units."""
    fixation_jitter: float = 0.012
    """Std of the driver's fixation jitter as a fraction of the frame width."""
    fixation_dropout: float = 0.05
    """Probability that a frame has no fixation (blink, tracker loss); such frames are written as 0,0."""
    observers: int = 5
    """Virtual observers whose fixations make the saliency map; observer 0's are the clip's fixations."""
    saliency_sigma: float = 0.035
    """Std of each fixation's Gaussian in the saliency map, as a fraction of the frame width."""


@dataclass
class SynthConfig:
    """One synthetic dataset: scene knobs, which layouts to write, how many clips, the seed."""

    name: str = "tiny"
    seed: int = 0
    formats: list[str] = field(default_factory=lambda: ["dada_small", "dad"])
    """Layouts to write, each into ``<out>/<format>``: any of dada_small, dad, dada2000, ccd, a3d."""
    codec: str = "XVID"
    """FourCC for .avi videos (XVID as in DADA-2000-small; FFV1 is lossless); .mp4 always uses mp4v."""
    scene: SceneConfig = field(default_factory=SceneConfig)
    dada_small: DadaSmallOutput = field(default_factory=DadaSmallOutput)
    dad: DadOutput = field(default_factory=DadOutput)
    ccd: CcdOutput = field(default_factory=CcdOutput)
    a3d: A3dOutput = field(default_factory=A3dOutput)
    feature_dim: int = 32
    """Length of the per-object descriptor in the ccd and a3d feature files, a stand-in for VGG-16's 4096
    (:mod:`drive.data.synthetic.features`): 3 g^2 grid colours + 5 box numbers, zero-padded."""
