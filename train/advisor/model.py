"""The gate: a small MLP from a candidate's input (30 values) to the expected
change of the final team score (M1 points).

Normalization lives inside the model as buffers fixed from the training
split (per-input mean and spread, and the mean and spread of the gain), so
the exported ONNX graph takes the raw `gate_input` and returns points.
"""

from __future__ import annotations

import torch
from torch import nn

from forecast.models import Normalized

from .data import GATE_INPUTS

HIDDEN = 64


class GateMLP(Normalized):
    """normalize → Linear(30→64) → ReLU → Linear(64→64) → ReLU → Linear(64→1) → points."""

    def __init__(self, hidden: int = HIDDEN) -> None:
        super().__init__(GATE_INPUTS)
        self.hidden = hidden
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

    def normalized(self, x: torch.Tensor) -> torch.Tensor:
        """The output in units of the gain's spread (what the loss sees)."""
        return self.net(self._inputs(x)).squeeze(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """[B, 30] raw inputs → [B] expected M1 gain in points."""
        return self.normalized(x) * self.y_std + self.y_mean


def parameter_count(model: nn.Module) -> int:
    """Trainable parameters (the normalization buffers are not parameters)."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
