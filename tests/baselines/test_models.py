"""The four feature anticipators: shapes, their losses worked by hand, and a short fit that learns."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from sklearn.metrics import roc_auc_score

from drive.baselines import (
    NAMES,
    BaselineConfig,
    FeatureBatch,
    accident_scores,
    build_baseline,
    collate_features,
    earliness_weight,
    exponential_loss,
)
from drive.baselines.layers import BayesianLinear, box_adjacency, masked_softmax
from drive.baselines.losses import uncertainty_ranking_loss, video_loss
from drive.baselines.ustring import uncertainties
from drive.vision.objects import roi_align

from .builders import feature_clip, small

VARIANTS = [(name, "none") for name in NAMES] + [("dsta", "score")]


def batch_of(clips: int = 4, seed: int = 0, **sizes) -> FeatureBatch:
    rng = np.random.default_rng(seed)
    return collate_features([feature_clip(rng, i % 2, **sizes) for i in range(clips)])


def two_clip_batch() -> FeatureBatch:
    """A positive with its accident at step 2 and a negative one step shorter (padded), 1 step per second."""
    features = torch.zeros(2, 3, 2, 4)
    mask = torch.tensor([[True, True, True], [True, True, False]])
    return FeatureBatch(features, torch.zeros(2, 3, 1, 4), torch.ones(2, 3, 1, dtype=torch.bool), mask,
                        torch.tensor([1, 0]), torch.tensor([2.0, 3.0]), torch.tensor([1.0, 1.0]))


@pytest.mark.parametrize(("name", "fusion"), VARIANTS)
def test_forward_backward_shapes(name, fusion):
    batch = batch_of(3, steps=7, objects=3, dim=5)
    model = build_baseline(BaselineConfig(name=name, fusion=fusion, **small(name)), feature_dim=5, num_objects=3)
    out = model(batch)
    assert out["logits"].shape == (3, 7, 2)
    if name != "ustring":
        assert out["attention"].shape == (3, 7, 3)
        sums = out["attention"].sum(-1)
        assert torch.allclose(sums, torch.ones_like(sums), atol=1e-6)  # over the real objects only
        assert torch.all(out["attention"][..., 2] == 0)  # the empty slot gets no weight
    if name in ("ustring", "dsta"):
        assert out["video_logits"].shape == (3, 2)
    terms = model.losses(batch, out, {"attc": 0.4, "batches": 2})
    terms["loss"].backward()
    assert math.isfinite(terms["loss"].item())
    grads = [p.grad for p in model.parameters() if p.requires_grad]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)
    assert sum(float(g.abs().sum()) for g in grads) > 0
    scores = accident_scores(out["logits"])
    assert torch.all((scores > 0) & (scores < 1))


def test_exponential_loss_by_hand():
    batch = two_clip_batch()
    logits = torch.zeros(2, 3, 2)  # every cross-entropy is ln 2
    weights = earliness_weight(batch)
    assert torch.allclose(weights[0], torch.tensor([math.exp(-1), 1.0, 1.0]))  # (toa - t - 1) / fps = 1, 0, -1
    assert torch.allclose(weights[1], torch.ones(3))
    # positive: ln2 (e^-1 + 1 + 1); negative: ln2 x 2 real steps; mean over the 2 clips
    expected = math.log(2) * (math.exp(-1) + 2 + 2) / 2
    assert exponential_loss(logits, batch).item() == pytest.approx(expected, rel=1e-6)
    # AdaLEA's shift of 1 s gives step 0 full weight too
    assert exponential_loss(logits, batch, shift=1.0).item() == pytest.approx(math.log(2) * 5 / 2, rel=1e-6)
    # a confident, correct positive step costs almost nothing
    logits[0, 2] = torch.tensor([-10.0, 10.0])
    assert exponential_loss(logits, batch).item() == pytest.approx(math.log(2) * (math.exp(-1) + 1 + 2) / 2,
                                                                   rel=1e-4)


def test_auxiliary_losses_by_hand():
    mask = torch.tensor([[True, True, True], [True, True, False]])
    u = torch.tensor([[0.2, 0.5, 0.1], [0.3, 0.1, 0.9]])
    # clip 0: 0.2 + 0.3 + 0; clip 1: 0.3 + 0 (its padded step ignored)
    assert uncertainty_ranking_loss(u, mask).item() == pytest.approx((0.5 + 0.3) / 2)
    batch = two_clip_batch()
    video = torch.tensor([[0.0, 0.0], [2.0, 0.0]])
    assert video_loss(video, batch).item() == pytest.approx((math.log(2) + math.log(1 + math.exp(-2))) / 2, rel=1e-6)
    p = torch.tensor([[[0.2, 0.8]], [[0.6, 0.4]]])  # two draws, one clip
    aleatoric, epistemic = uncertainties(p)
    assert aleatoric.item() == pytest.approx(((0.2 * 0.8) * 2 + (0.6 * 0.4) * 2) / 2)
    assert epistemic.item() == pytest.approx(2 * 0.2**2)  # p̄ = (0.4, 0.6): deviations ±0.2 in both classes


@pytest.mark.parametrize("name", NAMES)
def test_model_loss_is_the_papers_weighted_sum(name):
    batch = two_clip_batch()
    cfg = BaselineConfig(name=name, **small(name))
    model = build_baseline(cfg, feature_dim=4, num_objects=1)
    out = {"logits": torch.zeros(2, 3, 2), "object_logits": torch.zeros(2, 3, 2),
           "video_logits": torch.zeros(2, 2), "epistemic": torch.tensor([[0.1, 0.3, 0.2], [0.0, 0.2, 0.0]]),
           "kl": torch.tensor(50.0)}
    terms = model.losses(batch, out, {"attc": 1.0, "batches": 5})
    exp = math.log(2) * ((1.0 if name == "adalea" else math.exp(-1)) + 2 + 2) / 2
    assert terms["exp"].item() == pytest.approx(exp, rel=1e-6)
    if name in ("dsa", "adalea"):
        expected = exp
    elif name == "dsta":
        expected = exp + 10 * math.log(2)
    else:  # ustring: exp + 0.001 x kl / batches + 10 x video + 10 x ranking
        ranking = ((0.1 + 0.2) + 0.2) / 2
        assert terms["ranking"].item() == pytest.approx(ranking)
        expected = exp + 1e-3 * 50 / 5 + 10 * math.log(2) + 10 * ranking
    assert terms["loss"].item() == pytest.approx(expected, rel=1e-6)


def test_box_adjacency_by_hand():
    boxes = torch.tensor([[0.0, 0.0, 0.2, 0.2], [0.3, 0.4, 0.5, 0.6], [0.0, 0.0, 0.0, 0.0]])
    real = torch.tensor([True, True, False])
    a = box_adjacency(boxes, real, scale=1.0)
    # one edge (both directions) between the two real boxes: centres (0.1, 0.1), (0.4, 0.5), d^2 = 0.25
    # its weight exp(-0.25) is normalised over the two directed entries -> 0.5 each; + self-loops 1
    w = 0.5
    degree = 1 + w
    assert a[0, 1].item() == pytest.approx(w / degree, rel=1e-6)
    assert a[0, 0].item() == pytest.approx(1 / degree, rel=1e-6)
    assert a[2, 2].item() == pytest.approx(1.0)
    assert a[2, :2].abs().sum().item() == 0 and a[:2, 2].abs().sum().item() == 0
    assert torch.allclose(a, a.T)


def test_masked_softmax_of_an_empty_mask_is_zero():
    weights = masked_softmax(torch.randn(2, 3), torch.tensor([[False] * 3, [True, False, True]]))
    assert torch.all(weights[0] == 0)
    assert weights[1, 1] == 0 and weights[1].sum().item() == pytest.approx(1.0)


def test_bayesian_linear_log_probabilities():
    torch.manual_seed(0)
    layer = BayesianLinear(3, 2)
    x = torch.randn(4, 3)
    assert torch.equal(layer(x, sample=False), torch.nn.functional.linear(x, layer.weight_mu, layer.bias_mu))
    torch.manual_seed(1)
    layer(x, sample=True)
    torch.manual_seed(1)
    sigma = torch.nn.functional.softplus(layer.weight_rho)
    weight = layer.weight_mu + sigma * torch.randn_like(sigma)
    posterior = torch.distributions.Normal(layer.weight_mu, sigma).log_prob(weight).sum()
    mixture = torch.logsumexp(torch.stack([
        torch.distributions.Normal(0, 1.0).log_prob(weight) + math.log(0.5),
        torch.distributions.Normal(0, math.exp(-6)).log_prob(weight) + math.log(0.5)]), 0).sum()
    b_sigma = torch.nn.functional.softplus(layer.bias_rho)
    bias = layer.bias_mu + b_sigma * torch.randn_like(b_sigma)
    posterior += torch.distributions.Normal(layer.bias_mu, b_sigma).log_prob(bias).sum()
    mixture += torch.logsumexp(torch.stack([
        torch.distributions.Normal(0, 1.0).log_prob(bias) + math.log(0.5),
        torch.distributions.Normal(0, math.exp(-6)).log_prob(bias) + math.log(0.5)]), 0).sum()
    assert layer.log_posterior.item() == pytest.approx(posterior.item(), rel=1e-5)
    assert layer.log_prior.item() == pytest.approx(mixture.item(), rel=1e-5)


def test_ustring_scores_are_deterministic_in_eval_and_uncertainty_is_seeded():
    batch = batch_of(2)
    model = build_baseline(BaselineConfig(name="ustring", **small("ustring")), 8, 3).eval()
    assert torch.equal(model(batch)["logits"], model(batch)["logits"])
    first, second = model.uncertainty(batch, samples=4), model.uncertainty(batch, samples=4)
    assert torch.equal(first["epistemic"], second["epistemic"])
    assert torch.all(first["epistemic"] >= 0) and torch.all(first["aleatoric"] >= 0)
    assert not model.training


def test_roi_align_samples_the_box():
    height, width = 6, 8
    xs = torch.arange(width, dtype=torch.float32).expand(height, width)
    ys = torch.arange(height, dtype=torch.float32)[:, None].expand(height, width)
    fmap = torch.stack([xs, ys])[None]  # each cell holds its own pixel coordinates
    pooled = roi_align(fmap, torch.tensor([[[1.0, 1.0, 5.0, 3.0], [2.0, 4.0, 2.0, 4.0]]]), (height, width))
    assert torch.allclose(pooled, torch.tensor([[[3.0, 2.0], [2.0, 4.0]]]))  # box centres


@pytest.mark.parametrize(("name", "fusion"), VARIANTS)
def test_a_short_fit_drops_the_loss_and_beats_random(name, fusion):
    torch.manual_seed(0)
    train, held = batch_of(48, seed=1), batch_of(32, seed=2)
    cfg = BaselineConfig(name=name, fusion=fusion, dropout=0.0, **small(name, hidden_dim=16, embed_dim=16))
    model = build_baseline(cfg, 8, 3)
    optimizer = torch.optim.Adam(model.parameters(), lr=5e-3)
    losses = []
    for _ in range(25):  # full batches of the paper's whole loss (UString's variational term over 100 batches)
        terms = model.losses(train, model(train), {"batches": 100})
        optimizer.zero_grad()
        terms["loss"].backward()
        optimizer.step()
        losses.append(terms["exp"].item())
    assert losses[-1] < 0.5 * losses[0]
    model.eval()
    with torch.no_grad():
        scores = accident_scores(model(held)["logits"])
    video = [float(scores[i, : int(held.toa[i]) if held.labels[i] else None].max()) for i in range(held.size)]
    assert roc_auc_score(held.labels.numpy(), video) > 0.9  # held-out clips; random is 0.5
