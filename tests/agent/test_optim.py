"""LeanAdam is torch's fused Adam bit for bit, and the SAC update's shared encoder forwards change no number."""

import io

import numpy as np
import pytest
import torch

from drive.agent import AgentConfig, SACAgent
from drive.agent.optim import LeanAdam
from drive.seeding import seed_everything


def _model() -> torch.nn.Module:
    torch.manual_seed(0)
    return torch.nn.Sequential(torch.nn.Linear(6, 8), torch.nn.ReLU(), torch.nn.Linear(8, 3), torch.nn.Linear(3, 2))


def _groups(model, weight_decay):
    first, rest = list(model[0].parameters()), list(model[2].parameters()) + list(model[3].parameters())
    return [{"params": first}, {"params": rest, "weight_decay": weight_decay}]


def _train(optimizer_class, steps=12, weight_decay=1e-2, skip_last_layer_every=3, **kwargs):
    model = _model()
    opt = optimizer_class(_groups(model, weight_decay), lr=1e-2, **kwargs)
    g = torch.Generator().manual_seed(1)
    for k in range(steps):
        x = torch.randn(5, 6, generator=g)
        out = model[2](model[1](model[0](x)))
        if k % skip_last_layer_every:  # some steps leave the last layer without a gradient (torch skips it)
            out = model[3](out)
        opt.zero_grad(set_to_none=True)
        out.pow(2).mean().backward()
        opt.step()
    return model, opt


def test_lean_adam_matches_torch_fused_adam_bit_for_bit():
    reference, ref_opt = _train(torch.optim.Adam, fused=True)
    lean, lean_opt = _train(LeanAdam)
    for a, b in zip(reference.parameters(), lean.parameters(), strict=True):
        assert torch.equal(a, b)
    ref_state, lean_state = ref_opt.state_dict()["state"], lean_opt.state_dict()["state"]
    assert ref_state.keys() == lean_state.keys()
    for key in ref_state:
        for name in ("step", "exp_avg", "exp_avg_sq"):
            assert torch.equal(ref_state[key][name], lean_state[key][name]), (key, name)
    # the last layer missed a third of the steps: its step count says so, in both
    assert int(lean_state[len(lean_state) - 1]["step"]) == 8


def test_lean_adam_moves_parameters_and_resumes_from_a_state_dict():
    model, opt = _train(LeanAdam, steps=6)
    before = [p.detach().clone() for p in _model().parameters()]
    assert any(not torch.equal(a, b) for a, b in zip(before, model.parameters(), strict=True))
    buffer = io.BytesIO()
    torch.save(opt.state_dict(), buffer)
    resumed = LeanAdam(_groups(model, 1e-2), lr=1e-2)
    buffer.seek(0)
    resumed.load_state_dict(torch.load(buffer, weights_only=True))
    assert int(resumed.state_dict()["state"][0]["step"]) == 6


def test_lean_adam_takes_torch_path_with_a_closure():
    model = _model()
    opt = LeanAdam(model.parameters(), lr=1e-2)
    x = torch.randn(4, 6)

    def closure():
        opt.zero_grad()
        loss = model(x).pow(2).mean()
        loss.backward()
        return loss

    assert opt.step(closure) is not None  # torch's step returns the closure's loss


@pytest.mark.parametrize("variant", ["sac_rae", "sl"])
def test_the_update_reuses_encoder_forwards_without_changing_a_number(variant, monkeypatch):
    """The critic's encoder(obs) serves its next-hidden computation and the actor's serves the autoencoder step;
    recomputing them (as before) gives the same parameters and logs bit for bit."""
    def run(recompute: bool):
        seed_everything(0)
        agent = SACAgent(32, -np.ones(3), np.ones(3), AgentConfig(variant=variant))
        if recompute:
            original = agent._update_autoencoder
            agent._update_autoencoder = lambda state, latent=None: original(state)
            policy = agent.policy
            agent.policy = lambda state, hidden=None, deterministic=False, latent=None: policy(state, hidden,
                                                                                            deterministic)
        g = torch.Generator().manual_seed(0)
        logs = []
        for _ in range(6):
            n = 16
            batch = {"obs": torch.rand(n, 32, generator=g), "next_obs": torch.rand(n, 32, generator=g),
                     "action": torch.rand(n, 3, generator=g) * 2 - 1, "reward": torch.rand(n, generator=g),
                     "terminated": torch.zeros(n, dtype=torch.bool), "truncated": torch.zeros(n, dtype=torch.bool),
                     "time": torch.rand(n, generator=g) * 4, "label": torch.randint(0, 2, (n,), generator=g),
                     "toa": torch.full((n,), 3.0), "gt_fixation": torch.rand(n, 2, generator=g) * 2 - 1,
                     "gt_fixation_mask": torch.ones(n, dtype=torch.bool)}
            logs.append(agent.update(batch))
        return agent.state_dict(), logs

    (shared, shared_logs), (recomputed, recomputed_logs) = run(False), run(True)
    assert shared_logs == recomputed_logs
    assert all(torch.equal(shared[k], recomputed[k]) for k in shared)
    assert shared_logs[0]["loss/autoencoder"] != shared_logs[-1]["loss/autoencoder"]  # it learned
