"""The shipped cable segmenter's network: a small encoder–decoder built for two CPU cores.

Why this shape: the mask must cost at most ~30 ms for a 640×360 image on two cores, and it is
trained on those same cores. Full-resolution convolutions are what make segmentation networks
slow, so the network leaves full resolution at once (a stride-2 stem), works at 1/2 to 1/16 with
depthwise-separable blocks (a 3×3 per channel, then a 1×1 across channels: about a ninth of a
full 3×3's multiply-adds), gathers context at 1/16 with dilated blocks and the whole
picture's mean (a cable is told from a printed line by what lies around it), and returns to 1/2
through a U-Net decoder whose skip connections keep thin cables' edges. The logit comes out at
1/2 and is upsampled bilinearly outside the network (``OnnxMaskModel`` resizes an output smaller
than its input with OpenCV, several times faster than onnxruntime's Resize of the
full-resolution map; training does the same with torch's bilinear, which samples the same pixel
centres).

torch is a training-only dependency (``pip install -e '.[train]'``); inference runs the exported
ONNX file with onnxruntime (:mod:`perception.image.model`).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

__all__ = ["STRIDE", "CableNet"]

#: The input's height and width must be a multiple of this (four stride-2 steps).
STRIDE = 16


def _conv_bn(cin: int, cout: int, *, kernel: int = 3, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, kernel, stride, kernel // 2, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class _Separable(nn.Module):
    """Depthwise 3×3 (stride, dilation), pointwise 1×1; residual where the shape allows."""

    def __init__(self, cin: int, cout: int, *, stride: int = 1, dilation: int = 1) -> None:
        super().__init__()
        self.depthwise = nn.Sequential(
            nn.Conv2d(cin, cin, 3, stride, dilation, dilation=dilation, groups=cin, bias=False),
            nn.BatchNorm2d(cin),
            nn.ReLU(inplace=True),
        )
        self.pointwise = nn.Sequential(nn.Conv2d(cin, cout, 1, bias=False), nn.BatchNorm2d(cout))
        self.residual = stride == 1 and cin == cout

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.pointwise(self.depthwise(x))
        return F.relu(y + x if self.residual else y)


class _Up(nn.Module):
    """Fuse the coarser features into the encoder's of the next finer scale.

    ``conv(concat(up(x), skip))`` written as ``up(conv_x(x)) + conv_skip(skip)``: the same
    family of functions, but the 1×1 on the coarse side runs at the coarse resolution and only
    ``cout`` channels are upsampled, with no concatenation at the fine one (in onnxruntime the
    resize and the concat of the wide maps cost as much as all the convolutions of a scale).
    """

    def __init__(self, cin: int, cskip: int, cout: int) -> None:
        super().__init__()
        self.coarse = nn.Sequential(nn.Conv2d(cin, cout, 1, bias=False), nn.BatchNorm2d(cout))
        self.fine = nn.Sequential(nn.Conv2d(cskip, cout, 1, bias=False), nn.BatchNorm2d(cout))
        self.block = _Separable(cout, cout)

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        up = F.interpolate(self.coarse(x), size=skip.shape[-2:], mode="bilinear")
        return self.block(F.relu(up + self.fine(skip)))


class CableNet(nn.Module):
    """``(N, 3, H, W)`` normalised RGB → ``(N, 1, H/2, W/2)`` cable logit; H, W multiples of 16.

    Parameters
    ----------
    width : int, optional
        Channels at 1/2; 2×, 4× and 6× that at 1/4, 1/8 and 1/16.
    """

    def __init__(self, width: int = 16) -> None:
        super().__init__()
        c1, c2, c3, c4 = width, 2 * width, 4 * width, 6 * width
        self.stem = nn.Sequential(_conv_bn(3, c1, stride=2), _Separable(c1, c1))  # 1/2
        self.down2 = nn.Sequential(_Separable(c1, c2, stride=2), _Separable(c2, c2))  # 1/4
        self.down3 = nn.Sequential(_Separable(c2, c3, stride=2), _Separable(c3, c3))  # 1/8
        self.down4 = nn.Sequential(  # 1/16, context through dilation
            _Separable(c3, c4, stride=2),
            _Separable(c4, c4, dilation=2),
            _Separable(c4, c4, dilation=4),
        )
        # the whole picture's mean at 1/16, added back to every place: what kind of scene
        # this is (a rail, grout, a printed page) reaches every pixel's decision
        self.context = nn.Sequential(nn.Conv2d(c4, c4, 1), nn.ReLU(inplace=True))
        self.up3 = _Up(c4, c3, c3)
        self.up2 = _Up(c3, c2, c2)
        self.up1 = _Up(c2, c1, c1)
        self.head = nn.Conv2d(c1, 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        s1 = self.stem(x)
        s2 = self.down2(s1)
        s3 = self.down3(s2)
        y = self.down4(s3)
        y = y + self.context(y.mean(dim=(2, 3), keepdim=True))
        y = self.up1(self.up2(self.up3(y, s3), s2), s1)
        return self.head(y)  # at 1/2: the caller upsamples (cv2 at inference, torch in training)
