"""Adam for small networks: torch's fused kernel without the per-step bookkeeping around it.

DRIVE's agent steps three or four optimizers per update over networks of a few thousand weights each, so on a
CPU the time goes to Python, not arithmetic: ``torch.optim.Adam.step`` rebuilds its lists of parameters, grads
and moments, checks every state entry and regroups the tensors by device and dtype on every call (about 0.3 ms
of a 0.4 ms step at these sizes). :class:`LeanAdam` gathers those lists in one plain loop and calls the same
fused kernel with the same arguments, so its parameters, moments and step counts are bit for bit torch's
(``tests/agent/test_optim.py`` pins it). Anything outside the plain case (the first step, a closure, hooks,
amsgrad, a tensor learning rate) goes through ``torch.optim.Adam.step`` itself.
"""

from __future__ import annotations

import torch
from torch import Tensor


class LeanAdam(torch.optim.Adam):
    """``torch.optim.Adam(fused=True)`` whose :meth:`step` and :meth:`zero_grad` skip the per-call regrouping.

    Same constructor, state dict and results as the fused ``torch.optim.Adam``; the fast path is taken when
    every parameter with a gradient has its state (from the first step on), no step hook is registered and the
    groups are plain (no amsgrad, maximize, decoupled decay, differentiable or tensor lr). Parameters without a
    gradient are skipped, as torch skips them.
    """

    def __init__(self, params, lr: float = 1e-3, weight_decay: float = 0.0, **kwargs):
        kwargs.setdefault("fused", True)
        super().__init__(params, lr=lr, weight_decay=weight_decay, **kwargs)

    def _plain(self) -> bool:
        if self._optimizer_step_pre_hooks or self._optimizer_step_post_hooks:
            return False
        return all(group["fused"] and not (group["amsgrad"] or group["maximize"] or group["differentiable"]
                                           or group.get("decoupled_weight_decay", False)
                                           or isinstance(group["lr"], Tensor))
                   for group in self.param_groups)

    def _step_lists(self):
        """Per group: the parameters with a gradient, their grads, moments and step counts, as torch's step
        gathers them; None when one of them has no state yet (torch's step creates it)."""
        lists = []
        for group in self.param_groups:
            params, grads, exp_avgs, exp_avg_sqs, steps = [], [], [], [], []
            for p in group["params"]:
                if p.grad is None:
                    continue  # torch skips it too
                state = self.state.get(p)
                if not state:
                    return None
                params.append(p)
                grads.append(p.grad)
                exp_avgs.append(state["exp_avg"])
                exp_avg_sqs.append(state["exp_avg_sq"])
                steps.append(state["step"])
            lists.append((group, params, grads, exp_avgs, exp_avg_sqs, steps))
        return lists

    def step(self, closure=None):
        lists = self._step_lists() if closure is None and self._plain() else None
        if lists is None:
            return super().step(closure)
        with torch.no_grad():
            for group, params, grads, exp_avgs, exp_avg_sqs, steps in lists:
                if not params:
                    continue
                beta1, beta2 = group["betas"]
                torch._foreach_add_(steps, 1)
                torch._fused_adam_(params, grads, exp_avgs, exp_avg_sqs, [], steps, amsgrad=False, lr=group["lr"],
                                   beta1=beta1, beta2=beta2, weight_decay=group["weight_decay"], eps=group["eps"],
                                   maximize=False, grad_scale=None, found_inf=None)
        return None

    def zero_grad(self, set_to_none: bool = True) -> None:
        if not set_to_none:
            return super().zero_grad(set_to_none)
        for group in self.param_groups:
            for p in group["params"]:
                p.grad = None
