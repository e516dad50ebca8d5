"""A preallocated, vectorised replay buffer of single transitions, kept on the CPU or the training device.

One row is one transition of one env (the reference packed a whole ``B_env`` step into a slot; here a batched
step is written as ``B_env`` rows at once). Stored per row, with shapes for a buffer of capacity ``N``:

==================  ===================  ========  ==========================================================
key                 shape                dtype     meaning
==================  ===================  ========  ==========================================================
obs                 (N, obs_dim)         float32   s_t
action              (N, action_dim)      float32   a_t, in action coordinates [-1, 1]
reward              (N,)                 float32   r_t
next_obs            (N, obs_dim)         float32   s_{t+1}
terminated          (N,)                 bool      the MDP ended (bootstrapping stops)
truncated           (N,)                 bool      a time limit: the critic still bootstraps through it
hidden_h, hidden_c  (N, hidden_dim)      float32   recurrent state *before* acting on s_t (only hidden_dim > 0)
time                (N,)                 float32   seconds since the clip's start
label               (N,)                 int64     clip label: 1 accident, 0 normal, -1 unknown
toa                 (N,)                 float32   accident time in seconds, -1 for negatives / unknown
gt_fixation         (N, 2)               float32   ground-truth fixation of the next frame, action coords [-1, 1]
gt_fixation_mask    (N,)                 bool      whether ``gt_fixation`` is valid
fixation_scale      (N, 2)               float32   content box / frame (cols/W, rows/H): action units -> frame
next_time           (N,)                 float32   seconds since the clip's start at s_{t+1}
episode             (N,)                 int64     which episode (one play of one clip) the row belongs to; -1 unknown
step                (N,)                 int64     the step t of s_t within its episode; -1 unknown
prev                (N,)                 int64     the row of the same episode's step t - 1 (-1: none); set by ``add``
==================  ===================  ========  ==========================================================

Sequences (:meth:`ReplayBuffer.sample_sequences`) are read through ``episode``, ``step`` and ``prev``, never from
where rows happen to lie: ``add`` links each row to the row its episode wrote for the step before, and a link is
followed only while that row still holds the same episode's previous step (an overwritten row ends the sequence).

Fixes relative to the reference ``replay_buffer.py``:

* B1: the CPU buffer works on batched tensors from any device (inputs are moved, never fed to ``np.stack``),
  keeps the batch dimension as rows instead of flattening it into one vector, and stores the rnn state in its
  own tensors, so there is nothing to mis-slice.
* B5: ``hidden_h``/``hidden_c`` are the LSTM state the policy saw *before* acting on s_t (the reference stored
  the post-step state, so the actor update re-ran s_t from a state one step off). The state for s_{t+1} follows
  from it by running the recurrent cell on s_t, so it is not stored.
* ``terminated`` is kept apart from ``truncated`` (the reference had one ``done``). How a clip's last
  transition is stored is the agent's ``clip_end`` (``drive.training.rollout``): terminal by default, since the
  env has no next frame to bootstrap from.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

import numpy as np
import torch
from torch import Tensor

logger = logging.getLogger("drive.agent")

REQUIRED_KEYS = ("obs", "action", "reward", "next_obs", "terminated", "truncated")
HIDDEN_KEYS = ("hidden_h", "hidden_c")
LABEL_DEFAULTS: dict[str, float | int | bool] = {
    "time": 0.0,
    "label": -1,
    "toa": -1.0,
    "gt_fixation": 0.0,
    "gt_fixation_mask": False,
    "fixation_scale": 1.0,
    "next_time": 0.0,
    "episode": -1,
    "step": -1,
}
DERIVED_KEYS = ("prev",)
"""Fields the buffer fills itself (never given to ``add``)."""
FINITE_KEYS = ("obs", "action", "reward", "next_obs")
_META_KEYS = ("capacity", "obs_dim", "action_dim", "hidden_dim", "position", "size")

ArrayLike = Tensor | np.ndarray


def _layout(obs_dim: int, action_dim: int, hidden_dim: int) -> dict[str, tuple[tuple[int, ...], torch.dtype]]:
    """Per-row shape (without the leading N) and dtype of every stored tensor, in storage order."""
    layout: dict[str, tuple[tuple[int, ...], torch.dtype]] = {
        "obs": ((obs_dim,), torch.float32),
        "action": ((action_dim,), torch.float32),
        "reward": ((), torch.float32),
        "next_obs": ((obs_dim,), torch.float32),
        "terminated": ((), torch.bool),
        "truncated": ((), torch.bool),
    }
    if hidden_dim > 0:
        layout["hidden_h"] = ((hidden_dim,), torch.float32)
        layout["hidden_c"] = ((hidden_dim,), torch.float32)
    layout.update(
        {
            "time": ((), torch.float32),
            "label": ((), torch.int64),
            "toa": ((), torch.float32),
            "gt_fixation": ((2,), torch.float32),
            "gt_fixation_mask": ((), torch.bool),
            "fixation_scale": ((2,), torch.float32),
            "next_time": ((), torch.float32),
            "episode": ((), torch.int64),
            "step": ((), torch.int64),
            "prev": ((), torch.int64),
        }
    )
    return layout


def _numel(shape: tuple[int, ...]) -> int:
    return int(np.prod(shape, dtype=np.int64)) if shape else 1


def format_bytes(n: int) -> str:
    """``1610612736`` -> ``"1.5 GiB"`` (binary units)."""
    value = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024
    raise AssertionError("unreachable")


class ReplayBuffer:
    """Uniform replay over the last ``capacity`` transitions, preallocated as one tensor per field.

    Args:
        capacity: maximum number of transitions (rows); the oldest are overwritten once full.
        obs_dim: length D of an observation vector.
        action_dim: length of an action vector (3 for DRIVE: accident score + 2-D fixation).
        hidden_dim: size of the recurrent state (64 in DRIVE); 0 stores none.
        device: where the tensors live (CPU, or the training device to avoid host-to-device copies per update).
        memory_limit_mb: refuse to allocate more than this many MiB (2**20 bytes); ``None`` for no limit.
        generator: the torch generator ``sample`` draws from (CPU or CUDA); seed it for reproducible batches.
            Without one a CPU generator is seeded from torch's global stream, so ``seed_everything`` covers it.

    Raises:
        ValueError: capacity < 1, obs_dim or action_dim < 1, or hidden_dim < 0.
        MemoryError: the buffer would exceed ``memory_limit_mb`` (checked before anything is allocated), or the
            allocation itself failed.
    """

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        action_dim: int,
        hidden_dim: int = 0,
        device: str | torch.device = "cpu",
        memory_limit_mb: float | None = None,
        generator: torch.Generator | None = None,
    ) -> None:
        _check_dims(capacity, obs_dim, action_dim, hidden_dim)
        self.capacity = int(capacity)
        self.obs_dim, self.action_dim, self.hidden_dim = int(obs_dim), int(action_dim), int(hidden_dim)
        self.device = torch.device(device)
        self.layout = _layout(self.obs_dim, self.action_dim, self.hidden_dim)
        self.nbytes = self.capacity * self.row_nbytes
        self._check_memory_limit(memory_limit_mb)
        self._data = self._allocate()
        self.device = self._data["obs"].device  # "cuda" resolves to "cuda:0"
        self.generator = generator if generator is not None else _default_generator()
        self.position = 0  # next row to write
        self._size = 0
        self._last_row: dict[int, int] = {}  # episode -> the row holding its newest step
        logger.info(self.describe())

    # ------------------------------------------------------------------ size and memory

    @property
    def row_nbytes(self) -> int:
        """Bytes per stored transition, summed over all fields."""
        return sum(_numel(shape) * dtype.itemsize for shape, dtype in self.layout.values())

    @property
    def keys(self) -> tuple[str, ...]:
        """Names of the stored fields (also the keys of a sampled batch)."""
        return tuple(self.layout)

    def describe(self) -> str:
        """One line with the size, e.g. ``replay buffer: 1,000,000 transitions x 394 float32 = 1.5 GiB on cpu``.

        The per-row count is in float32 equivalents (bytes / 4) since bool and int64 fields are mixed in.
        """
        words = self.row_nbytes / 4
        per_row = f"{words:,.0f}" if words.is_integer() else f"{words:,.2f}"
        return (
            f"replay buffer: {self.capacity:,} transitions x {per_row} float32 = {format_bytes(self.nbytes)}"
            f" on {self.device}"
        )

    def _check_memory_limit(self, memory_limit_mb: float | None) -> None:
        if memory_limit_mb is None:
            return
        limit = int(memory_limit_mb * 2**20)
        if self.nbytes > limit:
            raise MemoryError(
                f"replay buffer of capacity {self.capacity:,} needs {self.nbytes:,} bytes "
                f"({format_bytes(self.nbytes)}: {self.row_nbytes:,} bytes per transition, obs_dim={self.obs_dim}, "
                f"hidden_dim={self.hidden_dim}) on {self.device}, over memory_limit_mb={memory_limit_mb} "
                f"({format_bytes(limit)}); lower the buffer capacity, or raise memory_limit_mb"
            )

    def _allocate(self) -> dict[str, Tensor]:
        try:
            return {
                key: torch.empty((self.capacity, *shape), dtype=dtype, device=self.device)
                for key, (shape, dtype) in self.layout.items()
            }
        except RuntimeError as err:  # CPU and CUDA allocators both raise RuntimeError subclasses
            raise MemoryError(f"could not allocate the {self.describe()}: {err}") from err

    # ------------------------------------------------------------------ writing

    def __len__(self) -> int:
        """Number of stored transitions, at most ``capacity``."""
        return self._size

    def add(self, batch: Mapping[str, ArrayLike]) -> None:
        """Write B transitions at once; the oldest rows are overwritten past ``capacity``.

        ``batch`` maps field names (see the module table) to arrays or tensors on any device, each with a leading
        batch dimension B. ``obs, action, reward, next_obs, terminated, truncated`` are required, and so are
        ``hidden_h, hidden_c`` when ``hidden_dim > 0`` (they are ignored otherwise). Missing labels default to
        time 0, label -1, toa -1, gt_fixation (0, 0), mask False. B may exceed ``capacity``: only the last
        ``capacity`` transitions are kept, in the rows they would have reached if added one by one.

        Raises:
            ValueError: a missing or unknown key, a wrong shape, or non-finite obs/action/reward/next_obs.
        """
        values = self._validate(batch)
        n = next(iter(values.values())).shape[0]
        if n == 0:
            return
        kept = min(n, self.capacity)
        rows = (self.position + (n - kept) + torch.arange(kept, device=self.device)) % self.capacity
        values["prev"] = self._links(values["episode"], values["step"], rows, n - kept)
        for key, value in values.items():
            self._data[key][rows] = value[n - kept :]
        self.position = (self.position + n) % self.capacity
        self._size = min(self._size + n, self.capacity)

    def _links(self, episode: Tensor, step: Tensor, rows: Tensor, skipped: int) -> Tensor:
        """``prev`` for B new rows: the row of each one's episode that holds its step t - 1 (-1 where none is
        known: an unknown episode, the first step, or a predecessor already overwritten)."""
        prev = torch.full_like(episode, -1)
        written = [-1] * skipped + rows.tolist()  # the rows the B transitions go to (-1: not kept)
        pending: dict[int, tuple[int, int]] = {}  # rows this call writes -> (episode, step)
        for i, (e, t) in enumerate(zip(episode.tolist(), step.tolist(), strict=True)):
            if e < 0:
                continue
            last = self._last_row.get(e)
            if last is not None and t > 0 and pending.get(last, self._stored(last)) == (e, t - 1):
                prev[i] = last
            if written[i] >= 0:
                self._last_row[e] = written[i]
                pending[written[i]] = (e, t)
        if len(self._last_row) > 2 * self.capacity:  # forget episodes whose rows are long gone
            self._last_row = {e: r for e, r in self._last_row.items() if self._stored(r)[0] == e}
        return prev

    def _stored(self, row: int) -> tuple[int, int]:
        """(episode, step) held by ``row`` now ((-1, -1) if it is not filled yet)."""
        if row >= self._size:
            return -1, -1
        return int(self._data["episode"][row]), int(self._data["step"][row])

    def _validate(self, batch: Mapping[str, ArrayLike]) -> dict[str, Tensor]:
        """Check keys, convert to the stored dtype/device, check shapes and finiteness."""
        allowed = set(REQUIRED_KEYS) | set(HIDDEN_KEYS) | set(LABEL_DEFAULTS)  # DERIVED_KEYS are not given
        unknown = sorted(set(batch) - allowed)
        if unknown:
            raise ValueError(f"unknown replay buffer keys {unknown}; allowed: {sorted(allowed)}")
        required = REQUIRED_KEYS + (HIDDEN_KEYS if self.hidden_dim > 0 else ())
        missing = [key for key in required if key not in batch]
        if missing:
            raise ValueError(f"missing required replay buffer keys {missing} (hidden_dim={self.hidden_dim})")
        n = _batch_length(torch.as_tensor(batch["obs"]))
        values: dict[str, Tensor] = {}
        for key, (shape, dtype) in self.layout.items():
            if key in DERIVED_KEYS:
                continue
            value = batch.get(key)
            if value is None:
                values[key] = torch.full((n, *shape), LABEL_DEFAULTS[key], dtype=dtype, device=self.device)
                continue
            values[key] = _to_row_tensor(key, value, (n, *shape), dtype, self.device)
        for key in FINITE_KEYS:
            if not bool(torch.isfinite(values[key]).all()):
                raise ValueError(f"replay buffer key {key!r} contains NaN or inf")
        return values

    # ------------------------------------------------------------------ reading

    def sample(self, batch_size: int) -> dict[str, Tensor]:
        """``batch_size`` transitions drawn uniformly with replacement from the filled rows.

        Returns a dict with the stored keys, each tensor of shape ``(batch_size, *row_shape)`` on ``device``.

        Raises:
            ValueError: the buffer is empty or ``batch_size < 1``.
        """
        if self._size == 0:
            raise ValueError("cannot sample from an empty replay buffer; add transitions first")
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        gen = self.generator
        rows = torch.randint(0, self._size, (batch_size,), generator=gen, device=gen.device).to(self.device)
        return {key: tensor[rows] for key, tensor in self._data.items()}

    def max_episode(self) -> int:
        """The highest episode id stored (-1 if none)."""
        return int(self._data["episode"][: self._size].max()) if self._size else -1

    def sample_sequences(self, count: int, length: int) -> dict[str, Tensor]:
        """``count`` runs of ``length`` consecutive steps of one episode each, every stored row as likely as any
        other to end one; an episode's early rows make runs that reach back before its start.

        Returns the stored keys shaped ``(count, length, *row_shape)``, oldest step first, and ``valid``
        ``(count, length)``: False at positions before the run's first known step (its episode's start, or a row
        already overwritten), which repeat that first row. The last position is always the sampled row.

        Raises:
            ValueError: the buffer is empty, ``count < 1`` or ``length < 1``.
        """
        if self._size == 0:
            raise ValueError("cannot sample from an empty replay buffer; add transitions first")
        if count < 1 or length < 1:
            raise ValueError(f"count and length must be >= 1, got count={count}, length={length}")
        gen, data = self.generator, self._data
        rows = torch.randint(0, self._size, (count,), generator=gen, device=gen.device).to(self.device)
        chain, valid = [rows], [torch.ones(count, dtype=torch.bool, device=self.device)]
        for _ in range(length - 1):
            current, ok = chain[-1], valid[-1]
            prev = data["prev"][current]
            linked = ok & (prev >= 0)
            safe = torch.where(linked, prev, current)
            linked &= (data["episode"][safe] == data["episode"][current]) & (data["step"][safe] ==
                                                                               data["step"][current] - 1)
            chain.append(torch.where(linked, safe, current))
            valid.append(linked)
        index = torch.stack(chain[::-1], dim=1)  # (count, length), oldest first
        batch = {key: tensor[index] for key, tensor in data.items()}
        batch["valid"] = torch.stack(valid[::-1], dim=1)
        return batch

    # ------------------------------------------------------------------ save / resume

    def state_dict(self) -> dict[str, object]:
        """The filled rows (copied to the CPU, no empty tail), counters, dims and the generator state.

        Only tensors and plain ints, so ``torch.load(path, weights_only=True)`` reads a saved copy. The rows are
        copies, not views, because ``torch.save`` of a view would write the whole underlying storage.
        """
        state: dict[str, object] = {
            "capacity": self.capacity,
            "obs_dim": self.obs_dim,
            "action_dim": self.action_dim,
            "hidden_dim": self.hidden_dim,
            "position": self.position,
            "size": self._size,
            "generator_state": self.generator.get_state(),
        }
        state["data"] = {key: t[: self._size].to("cpu", copy=True) for key, t in self._data.items()}
        return state

    def load_state_dict(self, state: Mapping[str, object]) -> None:
        """Restore rows, counters and generator state saved by :meth:`state_dict`.

        Raises:
            ValueError: missing entries, or a capacity, dimension, shape or dtype that differs from this buffer.
        """
        missing = [key for key in (*_META_KEYS, "generator_state", "data") if key not in state]
        if missing:
            raise ValueError(f"replay buffer state is missing {missing}")
        self._check_state_dims(state)
        size, position = int(state["size"]), int(state["position"])
        if not (0 <= size <= self.capacity and 0 <= position < self.capacity):
            raise ValueError(f"replay buffer state has size={size}, position={position} for capacity {self.capacity}")
        data = state["data"]
        if isinstance(data, Mapping) and "fixation_scale" not in data and "fixation_scale" in self.layout:
            # saved before the field existed: its transitions were scored in the picture's units, i.e. scale 1
            data = {**data, "fixation_scale": torch.ones(size, 2)}
        if isinstance(data, Mapping) and "episode" not in data:  # saved before sequences: no episode is known
            data = {**data, "next_time": torch.zeros(size), "episode": torch.full((size,), -1),
                    "step": torch.full((size,), -1), "prev": torch.full((size,), -1)}
        if not isinstance(data, Mapping) or set(data) != set(self.layout):
            got = sorted(data) if isinstance(data, Mapping) else type(data).__name__
            raise ValueError(f"replay buffer state holds fields {got}, expected {sorted(self.layout)}")
        for key, (shape, dtype) in self.layout.items():
            tensor = data[key]
            if tuple(tensor.shape) != (size, *shape) or tensor.dtype != dtype:
                raise ValueError(
                    f"replay buffer state field {key!r} is {tuple(tensor.shape)} {tensor.dtype}, "
                    f"expected {(size, *shape)} {dtype}"
                )
        for key in self.layout:
            self._data[key][:size] = data[key].to(self.device)
        self._size, self.position = size, position
        self.generator.set_state(state["generator_state"])
        self._last_row = {}
        order = (torch.arange(size) + (position if size == self.capacity else 0)) % self.capacity  # oldest first
        for row, episode in zip(order.tolist(), self._data["episode"][order.to(self.device)].tolist(), strict=True):
            if episode >= 0:
                self._last_row[episode] = row

    def _check_state_dims(self, state: Mapping[str, object]) -> None:
        mine = {"capacity": self.capacity, "obs_dim": self.obs_dim, "action_dim": self.action_dim}
        mine["hidden_dim"] = self.hidden_dim
        wrong = {key: state[key] for key, value in mine.items() if state[key] != value}
        if wrong:
            raise ValueError(f"replay buffer state does not match this buffer: saved {wrong}, this buffer has {mine}")


def _check_dims(capacity: int, obs_dim: int, action_dim: int, hidden_dim: int) -> None:
    if capacity < 1:
        raise ValueError(f"capacity must be >= 1, got {capacity}")
    if obs_dim < 1 or action_dim < 1:
        raise ValueError(f"obs_dim and action_dim must be >= 1, got obs_dim={obs_dim}, action_dim={action_dim}")
    if hidden_dim < 0:
        raise ValueError(f"hidden_dim must be >= 0 (0 stores no recurrent state), got {hidden_dim}")


def _default_generator() -> torch.Generator:
    # Seeded from torch's global stream so that seed_everything() makes an unseeded buffer reproducible too.
    seed = int(torch.randint(0, 2**62, (1,)).item())
    return torch.Generator().manual_seed(seed)


def _batch_length(value: Tensor) -> int:
    if value.ndim == 0:
        raise ValueError("replay buffer key 'obs' must have a leading batch dimension, got a scalar")
    return int(value.shape[0])


def _to_row_tensor(
    key: str, value: ArrayLike, shape: tuple[int, ...], dtype: torch.dtype, device: torch.device
) -> Tensor:
    """``value`` as a tensor of ``dtype`` on ``device``, after checking it has exactly ``shape``."""
    tensor = torch.as_tensor(value)
    if tuple(tensor.shape) != shape:
        raise ValueError(
            f"replay buffer key {key!r} has shape {tuple(tensor.shape)}, expected {shape} "
            f"(batch of {shape[0]} taken from 'obs')"
        )
    return tensor.to(device=device, dtype=dtype)
