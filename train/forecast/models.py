"""The forecasting networks of appendix B.3, long-term and short-term alike.

Both take the raw window-end feature rows of a mission, [B, 90, 18], and
return one M1 forecast per window, [B, 90]. What the forecast means (final M1
or M1 60 s ahead) is only a matter of the targets a model is trained on.

Normalization lives inside the model: the per-feature mean and standard
deviation of the training set, and the mean and standard deviation of the
training targets, are buffers, so the exported ONNX graph takes raw features
and returns points.
"""

from __future__ import annotations

import torch
from torch import nn

N_FEATURES = 18
WINDOWS = 90
D_MODEL = 64
HEADS = 2
FEEDFORWARD = 256


class Normalized(nn.Module):
    """Holds the normalization buffers of `n_inputs` raw inputs and a scalar
    target: both forecasting architectures and the advisor's gate."""

    def __init__(self, n_inputs: int = N_FEATURES) -> None:
        super().__init__()
        self.register_buffer("x_mean", torch.zeros(n_inputs))
        self.register_buffer("x_std", torch.ones(n_inputs))
        self.register_buffer("y_mean", torch.zeros(()))
        self.register_buffer("y_std", torch.ones(()))

    def set_normalization(self, x_mean, x_std, y_mean, y_std) -> None:
        """Sets the constants from training-set statistics.

        A feature that never varies in the training set keeps a scale of 1,
        so a different value at evaluation time stays a modest input instead
        of an enormous one.
        """
        x_std = torch.as_tensor(x_std, dtype=torch.float32).clone()
        x_std[x_std < 1e-3] = 1.0
        self.x_mean.copy_(torch.as_tensor(x_mean, dtype=torch.float32))
        self.x_std.copy_(x_std)
        self.y_mean.copy_(torch.as_tensor(float(y_mean)))
        self.y_std.copy_(torch.as_tensor(max(float(y_std), 1e-3)))

    def _inputs(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.x_mean) / self.x_std

    def _points(self, z: torch.Tensor) -> torch.Tensor:
        return z.squeeze(-1) * self.y_std + self.y_mean


class TransformerForecaster(Normalized):
    """Linear(18→64) → ReLU → one causal transformer encoder layer → Linear(64→1)."""

    architecture = (
        "Linear(18->64) -> ReLU -> TransformerEncoderLayer(d_model=64, nhead=2, "
        "dim_feedforward=256, causal mask, batch_first) -> Linear(64->1)"
    )

    def __init__(self, dropout: float = 0.1) -> None:
        super().__init__()
        self.embed = nn.Linear(N_FEATURES, D_MODEL)
        self.encoder = nn.TransformerEncoderLayer(
            d_model=D_MODEL,
            nhead=HEADS,
            dim_feedforward=FEEDFORWARD,
            dropout=dropout,
            batch_first=True,
        )
        self.head = nn.Linear(D_MODEL, 1)
        # Additive causal mask: window i attends to windows 0..=i only, so a
        # forecast never depends on the zero padding after the current window.
        mask = torch.full((WINDOWS, WINDOWS), float("-inf")).triu(1)
        self.register_buffer("causal_mask", mask, persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.embed(self._inputs(x)))
        h = self.encoder(h, src_mask=self.causal_mask)
        return self._points(self.head(h))


class StepwiseMLP(Normalized):
    """The baseline: each window on its own, the encoder swapped for Linear(64→256) + ReLU."""

    architecture = "Linear(18->64) -> ReLU -> Linear(64->256) -> ReLU -> Linear(256->1), per window"

    def __init__(self) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(N_FEATURES, D_MODEL),
            nn.ReLU(),
            nn.Linear(D_MODEL, FEEDFORWARD),
            nn.ReLU(),
            nn.Linear(FEEDFORWARD, 1),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self._points(self.net(self._inputs(x)))


ARCHITECTURES = {"transformer": TransformerForecaster, "mlp": StepwiseMLP}


def build(arch: str) -> Normalized:
    return ARCHITECTURES[arch]()


def parameter_count(model: nn.Module) -> int:
    """Trainable parameters (the normalization buffers are not parameters)."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
