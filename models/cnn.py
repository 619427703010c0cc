"""A small WDCNN-style 1-D CNN: a wide first kernel, then narrow convolutions.

The same backbone serves time windows (wide, strided first layer as in Zhang et al.
2017, "WDCNN"; global average pooling, so any window length) and order-domain envelope
spectra (shorter, unstrided first layer; a head that keeps 32 coarse positions, because
the order of a line is the diagnosis). CPU-friendly: 26 k / 152 k parameters. ``Ensemble`` averages several trained members.
"""

from __future__ import annotations

import itertools

import torch
from torch import nn


class WDCNN(nn.Module):
    POSITIONS = 32  # coarse positions the spectral head keeps along the order axis

    def __init__(self, in_channels: int, n_classes: int, input_kind: str = "time", width: int = 32,
                 dropout: float = 0.3):
        super().__init__()
        if input_kind == "time":
            first = nn.Conv1d(in_channels, 16, kernel_size=64, stride=16, padding=24)
        else:
            first = nn.Conv1d(in_channels, 16, kernel_size=9, stride=1, padding=4)
        layers = [first, nn.BatchNorm1d(16), nn.ReLU(), nn.MaxPool1d(2)]
        chans = [16, width, width * 2, width * 2]
        for a, b in itertools.pairwise(chans):
            layers += [nn.Conv1d(a, b, 3, padding=1), nn.BatchNorm1d(b), nn.ReLU(), nn.MaxPool1d(2)]
        self.features = nn.Sequential(*layers)
        # time windows: global average pooling (a fault is a fault wherever it sits in the
        # window); spectra: *where* a line sits is the diagnosis (BPFO vs BPFI orders), so
        # the head keeps POSITIONS coarse positions instead of averaging them away
        self.pool = None if input_kind == "time" else nn.AdaptiveAvgPool1d(self.POSITIONS)
        pooled = chans[-1] * (1 if self.pool is None else self.POSITIONS)
        self.head = nn.Sequential(nn.Dropout(dropout), nn.Linear(pooled, 64), nn.ReLU(),
                                  nn.Linear(64, n_classes))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.features(x)
        h = h.mean(dim=-1) if self.pool is None else self.pool(h).flatten(1)
        return self.head(h)


class Ensemble(nn.Module):
    """Members trained with different seeds, read as one: their class probabilities averaged.

    ``forward`` returns the log of the mean probability, so ``argmax`` and ``softmax`` of its
    output read the average (``softmax(log p) = p`` where ``p`` sums to one); inference only.
    """

    def __init__(self, members: list[nn.Module]):
        super().__init__()
        if not members:
            raise ValueError("an ensemble needs at least one member")
        self.members = nn.ModuleList(members)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        p = torch.stack([torch.softmax(m(x), dim=1) for m in self.members]).mean(dim=0)
        return torch.log(p.clamp_min(torch.finfo(p.dtype).tiny))
