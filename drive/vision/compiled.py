"""``torch.compile`` with a way back: a network that fails to compile (or to run compiled) runs eager instead,
with a warning saying why, so a switch that speeds a GPU up never stops a run."""

from __future__ import annotations

import logging

import torch

log = logging.getLogger("drive.vision")


class CompiledOrEager:
    """Calls ``torch.compile(module)``; compilation happens at the first call, so any exception there (or at
    ``torch.compile`` itself) is logged once and the eager ``module`` serves this call and every later one."""

    def __init__(self, module, **options):
        self.module, self.compiled = module, None
        try:
            self.compiled = torch.compile(module, **options)
        except Exception as err:  # noqa: BLE001  (any failure: eager is always correct)
            self._fall_back(err)

    @property
    def is_compiled(self) -> bool:
        return self.compiled is not None

    def _fall_back(self, err: Exception) -> None:
        log.warning("torch.compile of %s failed (%s: %s); running it eager", type(self.module).__name__,
                    type(err).__name__, str(err).splitlines()[0] if str(err) else "")
        self.compiled = None

    def __call__(self, *args, **kwargs):
        if self.compiled is not None:
            try:
                return self.compiled(*args, **kwargs)
            except Exception as err:  # noqa: BLE001
                self._fall_back(err)
        return self.module(*args, **kwargs)
