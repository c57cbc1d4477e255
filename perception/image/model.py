"""The ``"model"`` mask source: a segmentation network exported to ONNX, run with onnxruntime.

A station whose cables defeat the colour and background rules of :mod:`perception.image.masks`
sends its photos through a trained network instead (the CVF-DLO authors' DeepLabv3+, or any
one-channel "cable" network). The output is thresholded at the authors' level for their soft
masks by default and cleaned like every other source
(:func:`~perception.image.masks.clean_mask`), so a model and the masks it produced give the
same result.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from perception.image.io import SOFT_LEVEL, as_bgr
from perception.image.masks import MAX_HOLE_AREA, MIN_AREA, clean_mask, require_foreground
from schemas.errors import LoomError

__all__ = ["ModelError", "OnnxMaskModel"]


class ModelError(LoomError):
    """A segmentation model that cannot be loaded or answers with an unusable output."""

    status = 500
    title = "Segmentation model error"


class OnnxMaskModel:
    """The ``"model"`` source: a segmentation network in ONNX, run with onnxruntime.

    The session is created once, here; calls are thread-safe (onnxruntime's ``run`` is).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.onnx`` file. Its first input is ``(N, 3, H, W)`` float32 (``H``, ``W`` dynamic or
        large enough), its first output ``(N, 1, H', W')``, ``(N, H', W')`` or ``(H', W')``:
        one channel, a logit or a probability of "cable".
    stride : int, optional
        The network's output stride: the input is padded on the bottom and right to a multiple
        of it (mirror padding, which keeps the image statistics at the edge) and the output is
        cropped back. An output of another size than the padded input (e.g. 1/4 resolution) is
        resized bilinearly to it first.
    threads : int, optional
        ``intra_op_num_threads`` of the session; ``None`` leaves onnxruntime's default (all
        cores).
    output : {"auto", "logit", "probability"}, optional
        What the output holds. ``"auto"`` decides per call: any value outside [0, 1] means
        logits (a sigmoid is applied); otherwise probabilities. Name it where you know it: a
        logit map that happens to lie within [0, 1] would be misread.
    mean, std : sequence of 3 floats, optional
        Per-channel normalisation after scaling to 0–1 RGB (e.g. ImageNet's
        ``(0.485, 0.456, 0.406)``, ``(0.229, 0.224, 0.225)``); ``None`` leaves 0–1.
    rgb : bool, optional
        Feed RGB (default, what PyTorch models are trained on) or BGR channel order.
    threshold : float, optional
        Probability at or above which a pixel is cable. The default, 31/255 ≈ 0.122, is the
        CVF-DLO authors' level for their DeepLabv3+ masks, so that a model and the masks it
        produced (``masks_r101``, read with ``soft=True``) give the same result.
    providers : sequence of str, optional
        onnxruntime execution providers; default ``("CPUExecutionProvider",)``.
    max_hole_area, min_area : int, optional
        Clean-up, see :func:`clean_mask`.

    Raises
    ------
    ModelError
        The file cannot be loaded, or its input is not a 3-channel NCHW tensor.

    Examples
    --------
    >>> model = OnnxMaskModel("deeplab.onnx", stride=16, threads=2)  # doctest: +SKIP
    >>> mask = model(image_bgr)  # doctest: +SKIP
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        stride: int = 32,
        threads: int | None = None,
        output: Literal["auto", "logit", "probability"] = "auto",
        mean: Sequence[float] | None = None,
        std: Sequence[float] | None = None,
        rgb: bool = True,
        threshold: float = SOFT_LEVEL / 255.0,
        providers: Sequence[str] | None = None,
        max_hole_area: int = MAX_HOLE_AREA,
        min_area: int = MIN_AREA,
    ) -> None:
        import onnxruntime as ort

        if stride < 1:
            raise ValueError(f"stride must be ≥ 1, got {stride!r}")
        if threads is not None and threads < 1:
            raise ValueError(f"threads must be ≥ 1 or None, got {threads!r}")
        if output not in ("auto", "logit", "probability"):
            raise ValueError(f"output must be 'auto', 'logit' or 'probability', got {output!r}")
        if not 0 < threshold < 1:
            raise ValueError(f"threshold must be within (0, 1), got {threshold!r}")
        self.stride = int(stride)
        self.output = output
        self.rgb = rgb
        self.threshold = float(threshold)
        self.max_hole_area = max_hole_area
        self.min_area = min_area
        self._mean = _channel_vector(mean, "mean", default=0.0)
        self._std = _channel_vector(std, "std", default=1.0)
        if (self._std <= 0).any():
            raise ValueError(f"std must be > 0, got {std!r}")
        options = ort.SessionOptions()
        if threads is not None:
            options.intra_op_num_threads = int(threads)
            options.inter_op_num_threads = 1
        try:
            self._session = ort.InferenceSession(
                os.fspath(path),
                sess_options=options,
                providers=list(providers or ("CPUExecutionProvider",)),
            )
        except Exception as exc:  # onnxruntime raises its own, unexported exception types
            raise ModelError(f"cannot load the ONNX model {path}: {exc}", field="model") from exc
        inp = self._session.get_inputs()[0]
        dims = list(inp.shape)
        if len(dims) != 4 or (isinstance(dims[1], int) and dims[1] != 3):
            raise ModelError(
                f"model input {inp.name!r} must be (N, 3, H, W), got {inp.shape}", field="model"
            )
        self._input = inp.name
        self._output = self._session.get_outputs()[0].name

    def probabilities(self, image: NDArray[np.generic]) -> NDArray[np.float32]:
        """The model's cable probability for every pixel.

        Parameters
        ----------
        image : (H, W, 3) ndarray of uint8
            BGR.

        Returns
        -------
        prob : (H, W) ndarray of float32
            Within [0, 1].
        """
        bgr = as_bgr(image)
        h, w = bgr.shape[:2]
        ph, pw = -h % self.stride, -w % self.stride
        # mirror padding needs a pad smaller than the image; beyond that pad with zeros
        mode = cv2.BORDER_REFLECT_101 if ph < h and pw < w else cv2.BORDER_CONSTANT
        padded = cv2.copyMakeBorder(bgr, 0, ph, 0, pw, mode, value=(0, 0, 0))
        pixels = padded[..., ::-1] if self.rgb else padded
        x = (pixels.astype(np.float32) / 255.0 - self._mean) / self._std
        tensor = np.ascontiguousarray(x.transpose(2, 0, 1)[None], dtype=np.float32)
        try:
            (raw,) = self._session.run([self._output], {self._input: tensor})
        except Exception as exc:
            raise ModelError(f"the model failed on a {h}×{w} image: {exc}") from exc
        out = np.asarray(raw, dtype=np.float32)
        while out.ndim > 2 and out.shape[0] == 1:
            out = out[0]
        if out.ndim != 2:
            raise ModelError(f"model output must have one channel, got shape {np.shape(raw)}")
        if out.shape != padded.shape[:2]:
            size = (padded.shape[1], padded.shape[0])
            out = np.asarray(cv2.resize(out, size, interpolation=cv2.INTER_LINEAR), np.float32)
        out = out[:h, :w]
        if not np.isfinite(out).all():
            raise ModelError("model output holds NaN or infinite values")
        is_logit = self.output == "logit" or (
            self.output == "auto" and (out.min() < 0.0 or out.max() > 1.0)
        )
        if is_logit:
            out = 0.5 * (1.0 + np.tanh(0.5 * out))  # the sigmoid, without overflow
        return np.ascontiguousarray(np.clip(out, 0.0, 1.0), dtype=np.float32)

    def __call__(
        self, image: NDArray[np.generic], *, allow_empty: bool = False
    ) -> NDArray[np.bool_]:
        """The cable mask of a BGR image: probabilities ≥ ``threshold``, cleaned.

        Raises
        ------
        EmptyMask
            No cable found (unless ``allow_empty``).
        """
        mask = self.probabilities(image) >= self.threshold
        cleaned = clean_mask(mask, max_hole_area=self.max_hole_area, min_area=self.min_area)
        return require_foreground(cleaned, allow_empty=allow_empty, field="image")


def _channel_vector(
    values: Sequence[float] | None, name: str, *, default: float
) -> NDArray[np.float32]:
    if values is None:
        return np.full(3, default, dtype=np.float32)
    vec = np.asarray(values, dtype=np.float32).reshape(-1)
    if vec.shape != (3,) or not np.isfinite(vec).all():
        raise ValueError(f"{name} must be 3 finite floats, got {values!r}")
    return vec
