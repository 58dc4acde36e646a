"""The direction mapper (docs/design.md#models): an MLP F -> 16 -> 2 with one non-linearity."""

from __future__ import annotations

from torch import Tensor, nn


class DirectionMapper(nn.Module):
    """Map a fused feature to the logits of (left, right).

    ``Linear(F, hidden) - ReLU - Linear(hidden, 2)``; a softmax over the two logits gives
    the probabilities of turning left (column 0) and right (column 1).

    Args:
        in_features (int): size F of the fused feature (128).
        hidden (int): width of the middle layer (16).
        out_features (int): number of directions (2).

    Shapes:
        - **input:** :math:`(B, F)`
        - **output:** logits :math:`(B, 2)`
    """

    def __init__(self, in_features: int, hidden: int, out_features: int = 2) -> None:
        super().__init__()
        self.lin1 = nn.Linear(in_features, hidden)
        self.act = nn.ReLU()
        self.lin2 = nn.Linear(hidden, out_features)

    def hidden(self, x: Tensor) -> Tensor:
        """The middle layer after its ReLU: the "final" features of the t-SNE figure."""
        return self.act(self.lin1(x))

    def forward(self, x: Tensor) -> Tensor:
        """Logits ``(B, 2)`` of (left, right)."""
        return self.lin2(self.hidden(x))
