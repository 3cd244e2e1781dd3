"""The gate: a small MLP from a candidate's input (30 values) to the expected
change of the final team score (M1 points).

Normalization lives inside the model as buffers fixed from the training
split (per-input mean and spread, and the mean and spread of the gain), so
the exported ONNX graph takes the raw `gate_input` and returns points.
"""

from __future__ import annotations

import torch
from torch import nn

from .data import GATE_INPUTS

HIDDEN = 64


class GateMLP(nn.Module):
    """normalize → Linear(30→64) → ReLU → Linear(64→64) → ReLU → Linear(64→1) → points."""

    def __init__(self, hidden: int = HIDDEN) -> None:
        super().__init__()
        self.hidden = hidden
        self.register_buffer("x_mean", torch.zeros(GATE_INPUTS))
        self.register_buffer("x_std", torch.ones(GATE_INPUTS))
        self.register_buffer("y_mean", torch.zeros(()))
        self.register_buffer("y_std", torch.ones(()))
        self.net = nn.Sequential(
            nn.Linear(GATE_INPUTS, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, 1),
        )

    @property
    def architecture(self) -> str:
        h = self.hidden
        return (f"normalize -> Linear({GATE_INPUTS}->{h}) -> ReLU -> Linear({h}->{h}) -> ReLU "
                f"-> Linear({h}->1) -> points")

    def set_normalization(self, x_mean, x_std, y_mean, y_std) -> None:
        """Sets the constants from training-split statistics. An input that
        never varies there (a type no rule proposed) keeps a scale of 1, so a
        different value later stays a modest input."""
        x_std = torch.as_tensor(x_std, dtype=torch.float32).clone()
        x_std[x_std < 1e-3] = 1.0
        self.x_mean.copy_(torch.as_tensor(x_mean, dtype=torch.float32))
        self.x_std.copy_(x_std)
        self.y_mean.copy_(torch.as_tensor(float(y_mean)))
        self.y_std.copy_(torch.as_tensor(max(float(y_std), 1e-3)))

    def normalized(self, x: torch.Tensor) -> torch.Tensor:
        """The output in units of the gain's spread (what the loss sees)."""
        return self.net((x - self.x_mean) / self.x_std).squeeze(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """[B, 30] raw inputs → [B] expected M1 gain in points."""
        return self.normalized(x) * self.y_std + self.y_mean


def parameter_count(model: nn.Module) -> int:
    """Trainable parameters (the normalization buffers are not parameters)."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
