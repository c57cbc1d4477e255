"""Training the cable segmenter on CPU cores, and exporting it as one self-describing ONNX file.

The loop is plain supervised learning on random crops (:func:`~perception.image.segmenter.
composite.training_crop`): binary cross-entropy plus a soft Dice term (the Dice term keeps thin
cables, a few percent of the pixels, from being outvoted by the background), AdamW with a
one-cycle learning rate. Pairs are drawn per set with a weight ∝ √(set size), so a small set is
not drowned and a large one not repeated into memorisation.

The exported file carries what inference needs in its metadata (normalisation, channel order,
stride, threshold, largest side run at full resolution) and the trained weights themselves
(``loom.weights``, an ``.npz`` archive of plain arrays, base64), so ``--init default`` can
continue from the shipped model without torch's pickles, and a model file is its own record.

torch is imported here only; this module is the training extra's (``pip install -e '.[train]'``).
"""

from __future__ import annotations

import base64
import io
import math
import os
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from perception.image.segmenter.composite import Pair, background_photos, training_crop
from perception.image.segmenter.metadata import InferenceSettings, metadata_props

__all__ = [
    "PRECISIONS",
    "TrainConfig",
    "TrainedModel",
    "bf16_supported",
    "export_onnx",
    "normalise",
    "train_segmenter",
    "unpack_weights",
]

Progress = Callable[[int, int, float], None]

#: The forward pass's arithmetic a training may use (``TrainConfig.precision``).
PRECISIONS = ("fp32", "bf16")


@dataclass(frozen=True, slots=True)
class TrainConfig:
    """How a segmenter is trained; every field is recorded in the exported file."""

    epochs: int = 30
    #: Crops of each training picture per epoch.
    crops_per_image: int = 8
    crop: int = 256
    batch: int = 8
    learning_rate: float = 3e-3
    weight_decay: float = 1e-4
    width: int = 16
    seed: int = 0
    threads: int | None = None
    composite_share: float = 0.6
    #: Arithmetic of the forward pass: ``"bf16"`` (torch's CPU autocast: convolutions in
    #: bfloat16, weights, loss and optimiser in float32) or ``"fp32"``.
    precision: str = "fp32"

    def __post_init__(self) -> None:
        for name in ("epochs", "crops_per_image", "crop", "batch", "width"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)!r}")
        if self.crop % 16:
            raise ValueError(f"crop must be a multiple of 16, got {self.crop!r}")
        if self.threads is not None and self.threads < 1:
            raise ValueError(f"threads must be at least 1, got {self.threads!r}")
        if self.precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, got {self.precision!r}")


@dataclass(slots=True)
class TrainedModel:
    """The trained network's weights and how it came to be."""

    weights: dict[str, NDArray[np.float32]]
    config: TrainConfig
    steps: int
    final_loss: float
    record: dict[str, Any] = field(default_factory=dict)


def train_segmenter(
    pairs: Sequence[Pair],
    config: TrainConfig,
    *,
    init: dict[str, NDArray[np.float32]] | None = None,
    progress: Progress | None = None,
) -> TrainedModel:
    """Train :class:`~perception.image.segmenter.network.CableNet` on ``pairs``.

    Parameters
    ----------
    pairs : sequence of Pair
        The training pictures (held-out ones already removed).
    config : TrainConfig
    init : dict, optional
        Weights to start from (``--init default``: the shipped model's); ``None`` starts afresh.
    progress : callable, optional
        ``(step, steps, running_loss)`` after every step.
    """
    import torch

    from perception.image.segmenter.network import CableNet

    if not pairs:
        raise ValueError("no training pictures")
    if config.threads is not None:
        torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    torch.use_deterministic_algorithms(True, warn_only=True)
    rng = np.random.default_rng(config.seed)
    net = CableNet(config.width)
    if init is not None:
        net.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in init.items()})
    # channels last: torch's CPU kernels for the depthwise convolutions run about 1.8 times as
    # fast in that layout (a training step at width 24: 0.42 → 0.23 s on one core); torch
    # documents the keyword, its type stubs do not
    net = net.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
    steps = max(1, math.ceil(config.epochs * config.crops_per_image * len(pairs) / config.batch))
    optimiser = torch.optim.AdamW(
        net.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
    )
    schedule = torch.optim.lr_scheduler.OneCycleLR(
        optimiser, max_lr=config.learning_rate, total_steps=steps, pct_start=0.1
    )
    weights = _draw_weights(pairs)
    photos = background_photos()
    running = math.nan
    net.train()
    for step in range(steps):
        chosen = rng.choice(len(pairs), size=config.batch, p=weights)
        crops = [
            training_crop(
                pairs[i],
                rng,
                size=config.crop,
                others=pairs,
                photos=photos,
                composite_share=config.composite_share,
            )
            for i in chosen
        ]
        x = torch.from_numpy(np.stack([normalise(image) for image, _ in crops]))
        x = x.contiguous(memory_format=torch.channels_last)
        y = torch.from_numpy(np.stack([mask[None] for _, mask in crops]).astype(np.float32))
        optimiser.zero_grad(set_to_none=True)
        # bfloat16 where asked: on a CPU with AVX-512 a step is about 1.4 times as fast (width
        # 32, one core: 0.51 → 0.36 s); the logit goes back to float32 before the loss
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=config.precision == "bf16"):
            logit = net(x)
        loss = _loss(logit.float(), y)
        loss.backward()
        optimiser.step()
        schedule.step()
        value = float(loss.detach())
        running = value if math.isnan(running) else 0.98 * running + 0.02 * value
        if progress is not None:
            progress(step + 1, steps, running)
    state = {k: v.detach().contiguous().numpy().copy() for k, v in net.state_dict().items()}
    return TrainedModel(state, config, steps, running)


def normalise(image_bgr: NDArray[np.uint8]) -> NDArray[np.float32]:
    """BGR ``uint8`` → the network's ``(3, H, W)`` input (:data:`InferenceSettings` defaults)."""
    settings = InferenceSettings()
    rgb = image_bgr[..., ::-1].astype(np.float32) / 255.0
    x = (rgb - np.asarray(settings.mean, np.float32)) / np.asarray(settings.std, np.float32)
    return np.ascontiguousarray(x.transpose(2, 0, 1))


def export_onnx(
    model: TrainedModel, path: Path, *, record: dict[str, Any] | None = None
) -> InferenceSettings:
    """Write ``model`` as ONNX with its inference settings, record and weights in the metadata."""
    import onnx
    import torch

    from perception.image.segmenter.network import STRIDE, CableNet

    net = CableNet(model.config.width)
    net.load_state_dict({k: torch.from_numpy(v) for k, v in model.weights.items()})
    net.eval()
    settings = InferenceSettings(stride=STRIDE)
    dummy = torch.zeros(1, 3, 4 * STRIDE, 4 * STRIDE)
    buffer = io.BytesIO()
    with warnings.catch_warnings():  # the TorchScript exporter: no onnxscript dependency
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            net,
            (dummy,),
            cast(Any, buffer),  # a file-like object is accepted
            input_names=["image"],
            output_names=["logit"],
            dynamic_axes={"image": {0: "n", 2: "h", 3: "w"}, "logit": {0: "n", 2: "h", 3: "w"}},
            opset_version=17,
            dynamo=False,
        )
    proto = onnx.load_from_string(buffer.getvalue())
    info = {
        "config": asdict(model.config),
        "steps": model.steps,
        "final_loss": model.final_loss,
        **(record or {}),
    }
    for key, value in metadata_props(settings, info, _pack(model.weights)).items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    proto.producer_name = "loom segmenter train"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    onnx.save(proto, os.fspath(tmp))
    tmp.replace(path)
    return settings


def unpack_weights(text: str) -> dict[str, NDArray[np.float32]]:
    """The weights of ``loom.weights`` (see :func:`export_onnx`)."""
    with np.load(io.BytesIO(base64.b64decode(text)), allow_pickle=False) as archive:
        return {key: archive[key] for key in archive.files}


def _pack(weights: dict[str, NDArray[np.float32]]) -> str:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **cast(dict[str, Any], weights))
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def bf16_supported() -> bool:
    """Whether torch's CPU kernels run bfloat16 natively here (AVX-512 or AMX; elsewhere
    they emulate it, slower than float32)."""
    import torch

    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


def _draw_weights(pairs: Sequence[Pair]) -> NDArray[np.float64]:
    sizes: dict[str, int] = {}
    for pair in pairs:
        sizes[pair.group] = sizes.get(pair.group, 0) + 1
    per_group = {g: math.sqrt(n) / n for g, n in sizes.items()}
    w = np.array([per_group[p.group] for p in pairs], dtype=np.float64)
    return w / w.sum()


def _loss(logit: Any, target: Any) -> Any:
    import torch
    from torch.nn import functional as F

    logit = F.interpolate(logit, size=target.shape[-2:], mode="bilinear")  # as at inference
    bce = F.binary_cross_entropy_with_logits(logit, target)
    prob = torch.sigmoid(logit)
    inter = (prob * target).sum()
    dice = 1 - (2 * inter + 1) / (prob.sum() + target.sum() + 1)
    return bce + dice
