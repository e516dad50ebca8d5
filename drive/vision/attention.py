"""Attention fusion and the pooled state (DRIVE §7.3), and the observer that turns frames into states.

A state is made the way a driver looks. The bottom-up saliency S_bu of the frame and the top-down saliency S_td
of the frame foveated at the agent's fixation are each min-max normalised and fused,
``S = (1 - rho) * S_bu + rho * S_td``, with a fixed rho (static fusion) or rho = min(score, margin) from the
agent's last accident score (dynamic attention fusion). The state is
``[global max pool, global average pool]`` of ``S * bottom`` (the bottom features of the *un-foveated* frame),
each half L2-normalised: 2C numbers for C feature channels.

Bottom-up saliency and features do not depend on the agent, so the observer computes them once per frame and
keeps them (:class:`BottomUpCache`); a step then costs one network pass, the foveated one. Nor does the Laplacian
pyramid of a frame: with a :class:`BandCache` the observer splits each clip's frames into bands once, when it
computes or fetches the clip's bottom-up results, and a step's foveation is only the weighted collapse at the
fixation (bit for bit the same foveated frames).

Input normalisation: the saliency networks take RGB in [0, 1] and standardise it themselves (ImageNet mean/std,
as they were pretrained). ``input_norm="dataset"`` reproduces the reference environment instead (bug B24): each
frame, letterbox padding included, is standardised with the dataset's mean/std, the top-down pass foveates that
standardised frame, and the network sees it unchanged (the observer hands it over in the network's own input
convention, which its standardisation maps back to the same values up to rounding).
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import zlib
from collections import OrderedDict
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from .foveation import Foveator

log = logging.getLogger("drive.vision")

FUSIONS = ("dynamic", "static", "bottom_up")
INPUT_NORMS = ("imagenet", "dataset")


def minmax(maps: torch.Tensor, eps: float = 1e-6) -> torch.Tensor:
    """Per-map min-max normalisation of (B, 1, h, w) maps to [0, 1] (the reference's eps 1e-6)."""
    flat = maps.flatten(1)
    low = flat.min(dim=1).values.view(-1, 1, 1, 1)
    high = flat.max(dim=1).values.view(-1, 1, 1, 1)
    return (maps - low) / (high - low + eps)


def fuse(bottom_up: torch.Tensor, top_down: torch.Tensor, rho: torch.Tensor) -> torch.Tensor:
    """(1 - rho) * S_bu + rho * S_td for (B, 1, h, w) maps and rho (B,)."""
    rho = rho.view(-1, 1, 1, 1).to(bottom_up)
    return (1 - rho) * bottom_up + rho * top_down


def pool_state(saliency: torch.Tensor, features: torch.Tensor, normalize: bool = True) -> torch.Tensor:
    """State (B, 2C) = [max pool, avg pool] of ``saliency`` (B, 1, h, w) * ``features`` (B, C, h, w)."""
    weighted = (saliency * features).flatten(2)
    state_max, state_avg = weighted.max(dim=2).values, weighted.mean(dim=2)
    if normalize:  # each half separately, as the reference does
        state_max, state_avg = F.normalize(state_max, dim=1), F.normalize(state_avg, dim=1)
    return torch.cat([state_max, state_avg], dim=1)


def dynamic_rho(score: torch.Tensor, margin: float) -> torch.Tensor:
    """Dynamic attention fusion: the more the agent suspects an accident, the more top-down attention."""
    return torch.clamp(score, max=margin)


#: Version of the on-disk entry layout (see :class:`BottomUpCache`).
CACHE_FORMAT = 1


def entry_checksums(value: tuple[torch.Tensor, torch.Tensor]) -> list[int]:
    """CRC-32 of each tensor's dtype, shape and bytes: what an on-disk cache entry's header records."""
    sums = []
    for tensor in value:
        header = f"{tensor.dtype}{tuple(tensor.shape)}".encode()
        sums.append(zlib.crc32(tensor.contiguous().numpy().tobytes(), zlib.crc32(header)))
    return sums


class BottomUpCache:
    """Bottom-up maps and features per clip: an in-memory LRU bounded in bytes, and an optional folder.

    Values are (S_bu (T, 1, h, w), bottom (T, C, h, w)) float32 tensors kept on the CPU. On disk each clip is one
    file, ``<dir>/<key>.pt``, where the key (:func:`frames_key`) digests the clip's frames and the model's
    fingerprint (so entries of another network or layout are never served): a ``torch.save`` dict with
    ``format`` (:data:`CACHE_FORMAT`), ``key``, ``bottom_up``, ``features`` and ``crc32`` (the
    :func:`entry_checksums` of the two tensors), written to a temporary file and renamed into place, loaded with
    ``weights_only=True``. An entry that does not load, names another key, lacks its checksums or does not match
    them is reported, counted in ``rejected`` and treated as a miss, so the caller recomputes and rewrites it.
    ``drive-cache build`` fills such a folder ahead of training, sharded over processes. A folder that cannot be
    written (a shared, prebuilt cache on a read-only mount) still serves its entries: a miss is computed and kept
    in memory only, with one warning (``read_only``).
    """

    def __init__(self, memory_mb: float = 1024.0, directory: str | Path | None = None):
        self.limit = int(memory_mb * 2**20)
        self.directory = Path(directory) if directory else None
        self._items: OrderedDict[str, tuple[torch.Tensor, torch.Tensor]] = OrderedDict()
        self._bytes = 0
        self.hits = self.misses = self.rejected = 0
        self.read_only = False

    @staticmethod
    def _size(value) -> int:
        return sum(t.numel() * t.element_size() for t in value)

    def path(self, key: str) -> Path | None:
        return self.directory / f"{key}.pt" if self.directory else None

    def get(self, key: str) -> tuple[torch.Tensor, torch.Tensor] | None:
        if key in self._items:
            self._items.move_to_end(key)
            self.hits += 1
            return self._items[key]
        value = self.read(key)
        if value is not None:
            self._remember(key, value)
            self.hits += 1
            return value
        self.misses += 1
        return None

    def read(self, key: str) -> tuple[torch.Tensor, torch.Tensor] | None:
        """The folder's entry for ``key`` when it is there and intact; None otherwise (a damaged one is logged)."""
        path = self.path(key)
        if path is None or not path.is_file():
            return None
        try:
            data = torch.load(path, map_location="cpu", weights_only=True)
            value = (data["bottom_up"], data["features"])
        except Exception as err:  # noqa: BLE001  (any damage: the entry is recomputed and rewritten)
            log.warning("bottom-up cache entry %s is unreadable (%s: %s); recomputing and rewriting it", path,
                        type(err).__name__, str(err).splitlines()[0] if str(err) else "")
            self.rejected += 1
            return None
        problem = None
        if data.get("key", key) != key:
            problem = f"it holds the entry of {data.get('key')}"
        elif "crc32" not in data:
            problem = "it has no checksums (written before they were recorded)"
        elif list(data["crc32"]) != entry_checksums(value):
            problem = "its tensors do not match their checksums"
        if problem:
            log.warning("bottom-up cache entry %s is damaged: %s; recomputing and rewriting it", path, problem)
            self.rejected += 1
            return None
        return value

    def put(self, key: str, value: tuple[torch.Tensor, torch.Tensor]) -> None:
        value = tuple(v.detach().to("cpu", torch.float32).contiguous() for v in value)
        self._remember(key, value)
        if self.directory is None or self.read_only:
            return
        path = self.path(key)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.partial")
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            torch.save({"format": CACHE_FORMAT, "key": key, "bottom_up": value[0], "features": value[1],
                        "crc32": entry_checksums(value)}, tmp)
            os.replace(tmp, path)
        except (OSError, RuntimeError) as err:  # read-only or full: torch.save says RuntimeError for a path
            with contextlib.suppress(OSError):  # a half-written entry, where there is one
                tmp.unlink(missing_ok=True)
            self.read_only = True
            log.warning("bottom-up cache folder %s cannot be written (%s: %s); serving its entries and keeping "
                        "new ones in memory only", self.directory, type(err).__name__,
                        str(err).splitlines()[0] if str(err) else "")

    def _remember(self, key: str, value) -> None:
        size = self._size(value)
        if size > self.limit:
            return
        self._items[key] = value
        self._bytes += size
        while self._bytes > self.limit:
            _, old = self._items.popitem(last=False)
            self._bytes -= self._size(old)


class ClipBands:
    """One clip's foveation pyramids, on the observer's device: the (T, H, W, 3) uint8 frames they were made of
    (to recognise a frame exactly), the bands (T, C, h_i, w_i), finest first, and the low-pass residual."""

    __slots__ = ("frames", "bands", "lowpass", "prints")

    def __init__(self, frames: torch.Tensor, bands: list[torch.Tensor], lowpass: torch.Tensor, prints: list[bytes]):
        self.frames, self.bands, self.lowpass, self.prints = frames, bands, lowpass, prints

    @property
    def nbytes(self) -> int:
        return sum(t.numel() * t.element_size() for t in (self.frames, *self.bands, self.lowpass))


def image_prints(images: torch.Tensor) -> list[bytes]:
    """A short digest of each (B, C, H, W) image: a grid of about 32 x 32 of its values, with its size.

    Only a way to find candidates; frames whose grids agree are told apart by comparing them whole.
    """
    height, width = images.shape[-2:]
    grid = images[:, :, :: max(1, height // 32), :: max(1, width // 32)].to("cpu", torch.float32).contiguous()
    head = f"{tuple(images.shape[1:])}".encode()
    return [head + row.numpy().tobytes() for row in grid]


class BandCache:
    """Each clip's Laplacian bands (:class:`ClipBands`), an in-memory LRU bounded in bytes on the observer's device.

    A clip's entry takes ``T * (3 * H * W) * (4 * f + 1)`` bytes for T frames of H x W RGB: the float32 bands
    and residual, ``f`` times the frame's values (:func:`~drive.vision.foveation.band_memory_factor`, 4/3 for
    120x288 and 5 levels, 1.3330 for 480x640), and the uint8 frames, kept to recognise a frame exactly; so
    ``4 f + 1`` = 6.33 bytes per value, 1.58 times the float32 frames. An entry larger than the bound is not
    kept (its frames are foveated from scratch at each step, as without the cache); otherwise the least
    recently used clips make room, and the bound is never exceeded.
    """

    def __init__(self, memory_mb: float = 1024.0):
        if memory_mb < 0:
            raise ValueError(f"memory_mb must be >= 0, got {memory_mb}")
        self.limit = int(memory_mb * 2**20)
        self._items: OrderedDict[str, ClipBands] = OrderedDict()
        self._index: dict[bytes, list[tuple[str, int]]] = {}
        self._bytes = 0
        self.hits = self.misses = 0

    @property
    def nbytes(self) -> int:
        return self._bytes

    def __contains__(self, key: str) -> bool:
        return key in self._items

    def __len__(self) -> int:
        return len(self._items)

    def fits(self, nbytes: int) -> bool:
        return nbytes <= self.limit

    def touch(self, key: str) -> bool:
        """Mark ``key`` as just used; False if it is not kept."""
        if key not in self._items:
            return False
        self._items.move_to_end(key)
        return True

    def put(self, key: str, value: ClipBands) -> bool:
        """Keep ``value`` unless it alone exceeds the bound (then False), dropping the oldest clips as needed."""
        if key in self._items:
            self._drop(key)
        size = value.nbytes
        if size > self.limit:
            return False
        while self._items and self._bytes + size > self.limit:
            self._drop(next(iter(self._items)))
        self._items[key] = value
        self._bytes += size
        for t, fingerprint in enumerate(value.prints):
            self._index.setdefault(fingerprint, []).append((key, t))
        return True

    def _drop(self, key: str) -> None:
        value = self._items.pop(key)
        self._bytes -= value.nbytes
        for t, fingerprint in enumerate(value.prints):
            places = self._index[fingerprint]
            places.remove((key, t))
            if not places:
                del self._index[fingerprint]

    def find(self, images: torch.Tensor) -> list[tuple[ClipBands, int] | None]:
        """For each of the (B, 3, H, W) frames in [0, 1], the kept clip and frame index it is exactly, or None."""
        found: list[tuple[ClipBands, int] | None] = []
        for image, fingerprint in zip(images, image_prints(images), strict=True):
            match = None
            for key, t in self._index.get(fingerprint, ()):
                entry = self._items[key]
                if torch.equal(to_tensor(entry.frames[t:t + 1], image.device)[0], image):
                    match = (entry, t)
                    break
            found.append(match)
            if match is None:
                self.misses += 1
            else:
                self.hits += 1
        return found


def model_fingerprint(model: torch.nn.Module) -> str:
    """A digest of a model's class and every parameter and buffer: two models share cached maps only if equal."""
    digest = hashlib.sha1(type(model).__name__.encode())
    for name, tensor in sorted(model.state_dict().items()):
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()[:16]


def frames_key(frames: np.ndarray, fingerprint: str) -> str:
    """Cache key of a clip's frames under one model: the content, so a changed file cannot hit a stale entry."""
    digest = hashlib.sha1(fingerprint.encode())
    digest.update(str(frames.shape).encode())
    digest.update(np.ascontiguousarray(frames).tobytes())
    return digest.hexdigest()


def to_tensor(frames: np.ndarray | torch.Tensor, device: torch.device | str) -> torch.Tensor:
    """(T, H, W, 3) uint8 frames -> (T, 3, H, W) float32 in [0, 1] on ``device``."""
    frames = torch.as_tensor(frames, device=device)
    return frames.permute(0, 3, 1, 2).to(torch.float32).div_(255.0)


class AttentionObserver:
    """Turns frames and fixations into states with one saliency network (shared by both passes).

    Args:
        model: a saliency network, ``model(images (B,3,H,W) in [0,1]) -> (saliency (B,1,h,w), bottom (B,C,h,w))``.
        fusion: "dynamic" (rho = min(score, margin)), "static" (fixed ``rho``) or "bottom_up" (no top-down).
        sigma, levels: foveation parameters (sigma in pixels of the frame; None = min(H, W) / 6).
        state_norm: L2-normalise each half of the state.
        cache: where bottom-up results are kept; None computes them afresh for every clip.
        chunk: frames per network call when computing a clip's bottom-up maps.
        channels_last: run the network on NHWC memory (PyTorch's channels-last format), which its convolution
            kernels run faster on (1.1-1.3x on a CPU); the numbers differ from the default layout in the last
            digits (about 1e-4), so cached maps are keyed by the layout too.
        pyramid_filters, foveation_weights: the foveation's pyramid operators and band weights, see
            :class:`~drive.vision.foveation.Foveator` ("project"/"analytic" by default, "reference" to reproduce
            the reference's TorchFovea).
        input_norm: "imagenet" (the network's own standardisation of [0, 1] RGB, the default) or "dataset"
            (standardise with ``input_mean``/``input_std``, per RGB channel, as the reference environment does;
            needs a network that standardises with ``mean``/``std`` buffers, as MLNet and the light one do).
        band_cache: where each clip's foveation pyramids are kept, made by :meth:`bottom_up`, so that a step
            only collapses them at the fixations (the same foveated frames, bit for bit); None (the default)
            builds the pyramid of the current frames at every step. Frames not found in it (or a clip too large
            for it) are foveated from scratch.
        autocast_bf16: run the network under ``torch.autocast`` in bfloat16 (CUDA only; maps and features come
            back as float32). Off by default; cached maps are keyed by it.
        compile: run the network through ``torch.compile``, falling back to eager (with a warning) if it fails
            (:class:`~drive.vision.compiled.CompiledOrEager`); cached maps are keyed by it.
    """

    def __init__(self, model: torch.nn.Module, fusion: str = "dynamic", rho: float = 0.97, margin: float = 0.5,
                 sigma: float | None = None, levels: int = 5, state_norm: bool = True,
                 cache: BottomUpCache | None = None, device: str | torch.device = "cpu", chunk: int = 16,
                 channels_last: bool = True, pyramid_filters: str = "project", foveation_weights: str = "analytic",
                 input_norm: str = "imagenet", input_mean=None, input_std=None,
                 band_cache: BandCache | None = None, autocast_bf16: bool = False, compile: bool = False):
        if fusion not in FUSIONS:
            raise ValueError(f"fusion must be one of {FUSIONS}, got {fusion!r}")
        if input_norm not in INPUT_NORMS:
            raise ValueError(f"input_norm must be one of {INPUT_NORMS}, got {input_norm!r}")
        self.device = torch.device(device)
        self.memory_format = torch.channels_last if channels_last else torch.contiguous_format
        self.model = model.to(self.device, memory_format=self.memory_format).eval()
        self.foveator = Foveator(sigma=sigma, levels=levels, filters=pyramid_filters,
                                 weights=foveation_weights).to(self.device)
        self.fusion, self.rho, self.margin = fusion, rho, margin
        self.state_norm, self.cache, self.chunk = state_norm, cache, chunk
        self.fingerprint = model_fingerprint(self.model) + ("-nhwc" if channels_last else "")
        if autocast_bf16 and self.device.type != "cuda":
            raise ValueError(f"autocast_bf16 runs the network in bfloat16 on CUDA; the observer is on {self.device}")
        self.autocast = autocast_bf16
        self.network = self.model
        if compile:
            from .compiled import CompiledOrEager

            self.network = CompiledOrEager(self.model)
        self.fingerprint += ("-bf16" if autocast_bf16 else "") + ("-compiled" if compile else "")
        self.input_norm = input_norm
        if input_norm == "dataset":
            self._set_dataset_norm(input_mean, input_std)
        self.band_cache = band_cache
        # What a clip's bands depend on besides its frames: the pyramid and the standardisation, not the network.
        norm = "" if input_norm == "imagenet" else self.fingerprint.rsplit("-norm", 1)[1]
        self._band_tag = f"bands-{levels}-{pyramid_filters}-{input_norm}{norm}-{self.device}"

    def _set_dataset_norm(self, mean, std) -> None:
        """Keep the dataset statistics and the network's own, to hand standardised frames to the network."""
        if mean is None or std is None:
            raise ValueError("input_norm='dataset' needs input_mean and input_std (one value per RGB channel)")
        mean = torch.as_tensor(mean, dtype=torch.float32).flatten()
        std = torch.as_tensor(std, dtype=torch.float32).flatten()
        if mean.numel() != 3 or std.numel() != 3 or not bool((std > 0).all()):
            raise ValueError(f"input_mean and input_std need 3 values each, std > 0; got {mean.tolist()}, "
                             f"{std.tolist()}")
        own_mean, own_std = getattr(self.model, "mean", None), getattr(self.model, "std", None)
        if not isinstance(own_mean, torch.Tensor) or not isinstance(own_std, torch.Tensor):
            raise ValueError("input_norm='dataset' needs a saliency network that standardises its [0, 1] input "
                             "with `mean` and `std` buffers")
        self.input_mean = mean.view(1, 3, 1, 1).to(self.device)
        self.input_std = std.view(1, 3, 1, 1).to(self.device)
        self.fingerprint += "-norm" + ",".join(f"{v:.6g}" for v in (*mean.tolist(), *std.tolist()))

    def standardise(self, images: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) RGB in [0, 1] -> what the top-down pass foveates: the frames themselves, or with
        ``input_norm="dataset"`` ``(x - input_mean) / input_std`` per channel (padding included, so it is not 0)."""
        if self.input_norm == "imagenet":
            return images
        return (images - self.input_mean.to(images)) / self.input_std.to(images)

    def _network(self, standardised: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Run the network on the output of :meth:`standardise` (possibly foveated)."""
        if self.input_norm == "imagenet":
            images = standardised
        else:  # the network standardises with its own buffers: hand it the input those map back to ``z``
            images = standardised * self.model.std + self.model.mean
        images = images.contiguous(memory_format=self.memory_format)
        if self.autocast:
            with torch.autocast("cuda", dtype=torch.bfloat16):
                maps, features = self.network(images)
            maps, features = maps.float(), features.float()
        else:
            maps, features = self.network(images)
        return minmax(maps.contiguous()), features.contiguous()

    @property
    def state_dim(self) -> int:
        return 2 * int(self.model.out_channels)

    @torch.no_grad()
    def saliency(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Min-max normalised saliency (B, 1, h, w) and bottom features (B, C, h, w) of (B, 3, H, W) images in
        [0, 1] (returned contiguous, whatever layout the network ran in)."""
        return self._network(self.standardise(images))

    @torch.no_grad()
    def bottom_up(self, frames: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """Bottom-up maps (T, 1, h, w) and features (T, C, h, w) of a clip's (T, H, W, 3) uint8 frames."""
        key = frames_key(frames, self.fingerprint) if self.cache is not None else None
        if self.band_cache is not None and self.fusion != "bottom_up":
            self._cache_bands(frames, key)
        cached = self.cache.get(key) if key else None
        if cached is not None:
            return cached[0].to(self.device), cached[1].to(self.device)
        parts = [self.saliency(to_tensor(frames[i:i + self.chunk], self.device))
                 for i in range(0, len(frames), self.chunk)]
        # Contiguous, as the cache stores them: reductions over differently strided memory can differ in the
        # last bit, and cached and uncached observations must be identical.
        value = (torch.cat([p[0] for p in parts]).contiguous(), torch.cat([p[1] for p in parts]).contiguous())
        if key:
            self.cache.put(key, value)
        return value

    def next_rho(self, score: torch.Tensor) -> torch.Tensor:
        """rho for the next observation given the agent's accident scores (B,) in [0, 1]."""
        if self.fusion == "dynamic":
            return dynamic_rho(score, self.margin)
        if self.fusion == "static":
            return torch.full_like(score, self.rho)
        return torch.zeros_like(score)

    @torch.no_grad()
    def observe(self, images: torch.Tensor, bottom_up: torch.Tensor, features: torch.Tensor,
                fixations: torch.Tensor | None, rho: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """State (B, 2C) and fused saliency (B, 1, h, w).

        ``images`` (B, 3, H, W) in [0, 1] are the current frames, ``bottom_up``/``features`` their cached
        bottom-up results, ``fixations`` (B, 2) pixels where the agent looks (None: bottom-up only, as on the
        first step of an episode), ``rho`` (B,) the fusion weights.
        """
        fused = bottom_up
        if fixations is not None and self.fusion != "bottom_up":
            # As the reference, the standardised frame is foveated (the same as foveating first: the pyramid keeps
            # constants, so it commutes with per-channel standardisation up to rounding).
            standardised = self.standardise(images)
            if self.band_cache is None or images.dtype != torch.float32 or images.device != self.device:
                foveated = self.foveator(standardised, fixations)
            else:
                foveated = self.foveator.collapse_at(*self._pyramid(images, standardised), fixations)
            top_down, _ = self._network(foveated)
            fused = fuse(bottom_up, top_down, rho)
        return pool_state(fused, features, self.state_norm), fused

    def _cache_bands(self, frames: np.ndarray, key: str | None) -> None:
        """Split a clip's frames into foveation pyramids and keep them, unless kept already or too large."""
        height, width = frames.shape[1:3]
        key = hashlib.sha1(f"{key}/{self._band_tag}".encode()).hexdigest() if key else \
            frames_key(frames, self._band_tag)
        values = frames.shape[0] * frames.shape[3] * height * width
        if self.band_cache.touch(key) or not self.band_cache.fits(
                values * (4 * self.foveator.band_elements(height, width) / (height * width) + 1)):
            return
        # A copy: the frames are what a step's image is checked against, so they must not change with the clip's.
        data = torch.tensor(np.ascontiguousarray(frames), device=self.device)
        parts, prints = [], []
        for i in range(0, len(data), self.chunk):
            images = to_tensor(data[i:i + self.chunk], self.device)
            parts.append(self.foveator.pyramid(self.standardise(images)))
            prints += image_prints(images)
        bands = [torch.cat([p[0][level] for p in parts]) for level in range(self.foveator.levels)]
        self.band_cache.put(key, ClipBands(data, bands, torch.cat([p[1] for p in parts]), prints))

    def _pyramid(self, images: torch.Tensor, standardised: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor]:
        """The foveation pyramid of each current frame: its kept bands, or computed now where none are kept."""
        found = self.band_cache.find(images)
        missing = [j for j, match in enumerate(found) if match is None]
        if len(missing) == len(found):
            return self.foveator.pyramid(standardised)
        fresh = self.foveator.pyramid(standardised[missing]) if missing else None
        rows: list[tuple[list[torch.Tensor], torch.Tensor]] = []
        for j, match in enumerate(found):
            if match is None:
                k = missing.index(j)
                rows.append(([band[k:k + 1] for band in fresh[0]], fresh[1][k:k + 1]))
            else:
                entry, t = match
                rows.append(([band[t:t + 1] for band in entry.bands], entry.lowpass[t:t + 1]))
        bands = [torch.cat([row[0][level] for row in rows]) for level in range(self.foveator.levels)]
        return bands, torch.cat([row[1] for row in rows])
