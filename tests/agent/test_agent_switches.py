"""The agent's switches beyond the paper: the TD gradient in the encoder, the privileged critic, the score left
to the supervised loss, one temperature per head. Each against a value worked by hand or the paper's path."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from drive.agent import AgentConfig, SACAgent
from drive.agent import losses as L
from drive.seeding import seed_everything

from .test_sac import B, D, batch

LOW, HIGH = -np.ones(3, np.float32), np.ones(3, np.float32)


def agent(**overrides) -> SACAgent:
    seed_everything(0)
    return SACAgent(D, LOW, HIGH, AgentConfig(**overrides))


def encoder_grads_from_the_critic(scale: float) -> list[torch.Tensor | None]:
    sac = agent(critic_encoder_grad=scale)
    data = batch()
    sac.critic_optim.step = lambda *a, **k: None  # keep the weights: only the gradients are compared
    sac._update_critic(data, sac._stored_hidden(data))
    return [p.grad for p in sac.encoder.parameters()]


def test_critic_encoder_grad_scales_the_td_gradient_in_the_encoder():
    full, half, off = (encoder_grads_from_the_critic(s) for s in (1.0, 0.5, 0.0))
    assert all(g is not None and g.abs().sum() > 0 for g in full)
    for f, h in zip(full, half, strict=True):
        assert torch.allclose(h, 0.5 * f, rtol=1e-5, atol=1e-7 * float(f.abs().max()))
    assert all(g is None for g in off)  # the RAE loss alone moves the encoder


def test_privileged_inputs_by_hand():
    label = torch.tensor([1, 0, -1, 1])
    time = torch.tensor([1.0, 1.0, 1.0, 4.0])
    toa = torch.tensor([3.5, -1.0, -1.0, 0.5])
    expected = torch.tensor([[1, 0, 0.5, 0.2], [0, 1, 0, 0.2], [0, 0, 0, 0.2], [1, 0, -0.7, 0.8]])
    assert torch.allclose(L.privileged_inputs(label, time, toa), expected)


def test_a_privileged_critic_reads_the_label_and_the_time_to_the_accident():
    sac = agent(critic_privileged=True)
    assert sac.critic.input_dim == 64 + L.PRIVILEGED_DIM + 3
    data = batch()
    data["next_time"] = data["time"] + 1 / 6
    latent = sac.encoder(data["obs"])
    q_pos = sac.critic(sac._with_privileged(latent, {**data, "label": torch.ones(B, dtype=torch.long)}),
                       data["action"])[0]
    q_neg = sac.critic(sac._with_privileged(latent, {**data, "label": torch.zeros(B, dtype=torch.long)}),
                       data["action"])[0]
    assert not torch.allclose(q_pos, q_neg)
    logs = sac.update(data)
    assert math.isfinite(logs["loss/critic"])
    with pytest.raises(KeyError):  # the target reads s_{t+1}'s time: a batch without it is refused
        sac.update(batch())


def test_score_from_rl_false_leaves_the_score_head_to_the_supervised_loss():
    grads = {}
    for switch in (True, False):
        sac = agent(score_from_rl=switch, beta_accident=0.0, beta_fixation=0.0, actor_update_interval=1)
        sac.policy_optim.step = lambda *a, **k: None
        sac._update_actor(batch(), sac._stored_hidden(batch()))
        grads[switch] = [p.grad for p in sac.heads[0].parameters()], [p.grad for p in sac.heads[1].parameters()]
    score_rl, fixation_rl = grads[True]
    score_sl, fixation_sl = grads[False]
    assert any(g is not None and g.abs().sum() > 0 for g in score_rl)
    assert all(g is None or not g.any() for g in score_sl)  # neither Q nor the entropy term reach the score head
    assert all(g is not None and g.abs().sum() > 0 for g in fixation_sl[:2])
    # the entropy target is the fixation's alone
    assert agent(score_from_rl=False).target_entropy == -2.0 and agent().target_entropy == -3.0


def test_one_temperature_per_head():
    sac = agent(alpha_per_head=True, alpha=0.01)
    assert sac.log_alpha.shape == (2,) and sac.target_entropy == [-1.0, -2.0]
    log_probs = torch.tensor([[1.0, 2.0]])
    assert sac.entropy_term(log_probs).item() == pytest.approx(0.01 * 3)
    # J = -sum_h log alpha_h (log pi_h + H_h): its gradient on each head's log alpha is its own
    loss = sac._temperature_loss(torch.tensor([[0.5, 1.0]]))
    loss.backward()
    assert sac.log_alpha.grad.tolist() == pytest.approx([-(0.5 - 1.0), -(1.0 - 2.0)])
    logs = sac.update(batch())
    assert "train/alpha_fixation" in logs
    single = agent(alpha=0.01)
    assert single.entropy_term(log_probs).item() == pytest.approx(0.03)
