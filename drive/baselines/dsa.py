"""DSA-RNN (Chan et al., ACCV 2016) and AdaLEA (Suzuki et al., CVPR 2018).

DSA-RNN: at each step an LSTM reads the frame's embedded feature together with a soft-attention average of the
embedded object features, the attention driven by the previous hidden state; a linear predictor gives the
step's accident logits. Trained with the exponential loss (:mod:`.losses`).

AdaLEA is the same network trained with the adaptive loss for early anticipation: the exponential penalty's
full-weight window is moved earlier by ``gamma`` times the previous epoch's validation ATTC, so the loss keeps
asking for earlier alarms as the model gets earlier. (The paper's network is a QRNN with an extra global feature
pretrained on a private database; the issue asks for the loss on the DSA network, which isolates its effect.)
"""

from __future__ import annotations

import torch
from torch import nn

from .batch import FeatureBatch
from .config import BaselineConfig
from .layers import SoftAttention
from .losses import exponential_loss


class DSA(nn.Module):
    """(B, T, 1+N, D) features -> per-step logits (B, T, 2) and object attention (B, T, N)."""

    def __init__(self, feature_dim: int, num_objects: int, cfg: BaselineConfig):
        super().__init__()
        self.cfg = cfg
        self.adaptive = cfg.name == "adalea"
        self.embed = nn.Sequential(nn.Linear(feature_dim, cfg.embed_dim), nn.ReLU())
        self.attention = SoftAttention(cfg.hidden_dim, cfg.embed_dim, cfg.att_dim)
        self.cell = nn.LSTMCell(2 * cfg.embed_dim, cfg.hidden_dim)
        self.head = nn.Sequential(nn.Dropout(cfg.dropout), nn.Linear(cfg.hidden_dim, 2))

    def forward(self, batch: FeatureBatch) -> dict[str, torch.Tensor]:
        x = self.embed(batch.features)
        b = batch.size
        h = x.new_zeros(b, self.cfg.hidden_dim)
        c = x.new_zeros(b, self.cfg.hidden_dim)
        logits, weights = [], []
        for x_t, real in zip(x.unbind(1), batch.objects.unbind(1), strict=True):  # unbound once (see UString)
            attended, alpha = self.attention(h, x_t[:, 1:], real)  # from h_{t-1}
            h, c = self.cell(torch.cat([x_t[:, 0], attended], dim=-1), (h, c))
            logits.append(self.head(h))
            weights.append(alpha)
        return {"logits": torch.stack(logits, 1), "attention": torch.stack(weights, 1)}

    def losses(self, batch: FeatureBatch, out: dict, context: dict) -> dict[str, torch.Tensor]:
        # AdaLEA: the penalty window shifted by gamma x the previous epoch's validation ATTC (0 before any)
        shift = self.cfg.adalea_gamma * context.get("attc", 0.0) if self.adaptive else 0.0
        loss = exponential_loss(out["logits"], batch, shift)
        return {"exp": loss, "loss": loss}
