"""The ``"model"`` mask source: a segmentation network exported to ONNX, run with onnxruntime.

A station whose cables defeat the colour and background rules of :mod:`perception.image.masks`
sends its photos through a trained network instead (the CVF-DLO authors' DeepLabv3+, or any
one-channel "cable" network). The output is thresholded at the authors' level for their soft
masks by default and cleaned like every other source
(:func:`~perception.image.masks.clean_mask`), so a model and the masks it produced give the
same result.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from perception.image.clean import clean_mask_fast
from perception.image.io import SOFT_LEVEL, as_bgr
from perception.image.masks import MAX_HOLE_AREA, MIN_AREA, require_foreground
from perception.image.segmenter.metadata import InferenceSettings, settings_from_metadata
from schemas.errors import LoomError

__all__ = ["InvalidModel", "ModelError", "OnnxMaskModel"]

#: A network that is not a Loom segmenter: 0–1 RGB, stride 32, logits or probabilities told
#: apart per call, the CVF-DLO authors' threshold for their DeepLabv3+ masks, no resizing.
_FOREIGN = InferenceSettings(
    mean=(0.0, 0.0, 0.0),
    std=(1.0, 1.0, 1.0),
    stride=32,
    output="auto",
    threshold=SOFT_LEVEL / 255.0,
    max_side=1 << 30,
)


class ModelError(LoomError):
    """A segmentation model that cannot be loaded or answers with an unusable output.

    A 422 naming ``model``: the file is the caller's (uploaded, named on the command line or
    by a station), and what is wrong with it is theirs to fix.
    """

    status = 422
    title = "Unusable segmentation model"

    def __init__(self, detail: str, *, field: str | None = "model", **kwargs: Any) -> None:
        super().__init__(detail, field=field, **kwargs)


class InvalidModel(ModelError):
    """The file is not ONNX, or its input or output is not a one-channel image network."""


class OnnxMaskModel:
    """The ``"model"`` source: a segmentation network in ONNX, run with onnxruntime.

    The session is created once, here; calls are thread-safe (onnxruntime's ``run`` is).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.onnx`` file. Its first input is ``(N, 3, H, W)`` float32 (``H``, ``W`` dynamic or
        large enough), its first output ``(N, 1, H', W')``, ``(N, H', W')`` or ``(H', W')``:
        one channel, a logit or a probability of "cable".
    stride, output, mean, std, rgb, threshold, max_side : optional
        ``None`` (default): what the file declares if it is a Loom segmenter
        (:mod:`perception.image.segmenter.metadata`: its training normalisation, stride 16,
        logits, threshold 0.5, longer side at most 1024 px), else the values for a foreign
        network named below.
    stride : int
        The network's output stride: the input is padded on the bottom and right to a multiple
        of it (mirror padding, which keeps the image statistics at the edge) and the output is
        cropped back. An output of another size than the padded input (e.g. 1/4 resolution) is
        resized bilinearly to it first. Foreign networks: 32.
    threads : int, optional
        ``intra_op_num_threads`` of the session; ``None`` leaves onnxruntime's default (all
        cores).
    output : {"auto", "logit", "probability"}
        What the output holds. ``"auto"`` (foreign networks) decides per call: any value
        outside [0, 1] means logits (a sigmoid is applied); otherwise probabilities. Name it
        where you know it: a logit map that happens to lie within [0, 1] would be misread.
    mean, std : sequence of 3 floats
        Per-channel normalisation after scaling to 0–1 RGB (e.g. ImageNet's
        ``(0.485, 0.456, 0.406)``, ``(0.229, 0.224, 0.225)``); foreign networks: 0 and 1.
    rgb : bool
        Feed RGB (what PyTorch models are trained on; the default) or BGR channel order.
    threshold : float
        Probability at or above which a pixel is cable. Foreign networks: 31/255 ≈ 0.122, the
        CVF-DLO authors' level for their DeepLabv3+ masks, so that a model and the masks it
        produced (``masks_r101``, read with ``soft=True``) give the same result.
    max_side : int
        Longer side above which the image is resized down before the network (see
        :meth:`probabilities`); foreign networks: never.
    providers : sequence of str, optional
        onnxruntime execution providers; default ``("CPUExecutionProvider",)``.
    max_hole_area, min_area : int, optional
        Clean-up, see :func:`clean_mask`.

    Raises
    ------
    InvalidModel
        The file cannot be loaded, its input is not a 3-channel NCHW tensor, or its answer to
        a blank image is not one channel (a 422 naming ``model``).

    Examples
    --------
    >>> model = OnnxMaskModel("deeplab.onnx", stride=16, threads=2)  # doctest: +SKIP
    >>> mask = model(image_bgr)  # doctest: +SKIP
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        stride: int | None = None,
        threads: int | None = None,
        output: Literal["auto", "logit", "probability"] | None = None,
        mean: Sequence[float] | None = None,
        std: Sequence[float] | None = None,
        rgb: bool | None = None,
        threshold: float | None = None,
        max_side: int | None = None,
        providers: Sequence[str] | None = None,
        max_hole_area: int = MAX_HOLE_AREA,
        min_area: int = MIN_AREA,
    ) -> None:
        import onnxruntime as ort

        _check_arguments(stride, threads, output, threshold)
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
            declared = settings_from_metadata(self._session.get_modelmeta().custom_metadata_map)
        except ValueError as exc:  # a Loom segmenter whose metadata is damaged
            raise InvalidModel(f"the model {path} {exc}") from exc
        except Exception as exc:  # onnxruntime raises its own, unexported exception types
            raise InvalidModel(f"cannot load the ONNX model {path}: {exc}") from exc
        #: The settings the file declares (a Loom segmenter), else ``None``.
        self.declared = declared
        base = declared or _FOREIGN
        stride = base.stride if stride is None else stride
        threshold = base.threshold if threshold is None else threshold
        output = base.output if output is None else output
        self.max_side = base.max_side if max_side is None else int(max_side)
        if self.max_side < stride:
            raise ValueError(f"max_side must be ≥ stride, got {self.max_side!r}")
        self.stride = int(stride)
        self.output = output
        self.rgb = base.rgb if rgb is None else rgb
        self.threshold = float(threshold)
        self.max_hole_area = max_hole_area
        self.min_area = min_area
        self._mean = _channel_vector(base.mean if mean is None else mean, "mean")
        self._std = _channel_vector(base.std if std is None else std, "std")
        if (self._std <= 0).any():
            raise ValueError(f"std must be > 0, got {std!r}")
        inp = self._session.get_inputs()[0]
        dims = list(inp.shape)
        if len(dims) != 4 or (isinstance(dims[1], int) and dims[1] != 3):
            raise InvalidModel(f"model input {inp.name!r} must be (N, 3, H, W), got {inp.shape}")
        self._input = inp.name
        self._output = self._session.get_outputs()[0].name
        self._probe(dims)

    def _probe(self, dims: list[Any]) -> None:
        """Run the network once on a small blank image, so a wrong output fails at load."""
        side = [d if isinstance(d, int) and d > 0 else 2 * self.stride for d in dims[2:]]
        try:
            self._run(np.zeros((side[0], side[1], 3), np.uint8))
        except ModelError as exc:
            raise InvalidModel(f"the model does not answer as a cable segmenter: {exc}") from exc

    def probabilities(self, image: NDArray[np.generic]) -> NDArray[np.float32]:
        """The model's cable probability for every pixel.

        Images whose longer side exceeds ``max_side`` are resized down to it first (the scales
        the network was trained at; a 4000-pixel photo's cables would be wider than anything
        it saw) and the probabilities resized back.

        Parameters
        ----------
        image : (H, W, 3) ndarray of uint8
            BGR.

        Returns
        -------
        prob : (H, W) ndarray of float32
            Within [0, 1].
        """
        out, is_logit = self._answer(as_bgr(image))
        if is_logit:
            out = 0.5 * (1.0 + np.tanh(0.5 * out))  # the sigmoid, without overflow
        return np.ascontiguousarray(np.clip(out, 0.0, 1.0), dtype=np.float32)

    def __call__(
        self, image: NDArray[np.generic], *, allow_empty: bool = False
    ) -> NDArray[np.bool_]:
        """The cable mask of a BGR image: probabilities ≥ ``threshold``, cleaned.

        A logit output is compared with the threshold's logit, so no sigmoid is computed.

        Raises
        ------
        EmptyMask
            No cable found (unless ``allow_empty``).
        """
        out, is_logit = self._answer(as_bgr(image))
        level = math.log(self.threshold / (1.0 - self.threshold)) if is_logit else self.threshold
        mask = out >= level
        cleaned = clean_mask_fast(mask, max_hole_area=self.max_hole_area, min_area=self.min_area)
        return require_foreground(cleaned, allow_empty=allow_empty, field="image")

    def _answer(self, bgr: NDArray[np.uint8]) -> tuple[NDArray[np.float32], bool]:
        """The network's output at the image's size, and whether it holds logits."""
        h, w = bgr.shape[:2]
        scale = self.max_side / max(h, w)
        if scale >= 1:
            return self._run(bgr)
        small = (max(1, round(w * scale)), max(1, round(h * scale)))
        out, is_logit = self._run(np.asarray(cv2.resize(bgr, small, interpolation=cv2.INTER_AREA)))
        big = cv2.resize(out, (w, h), interpolation=cv2.INTER_LINEAR)
        return np.asarray(big, np.float32), is_logit

    def _tensor(self, padded: NDArray[np.uint8]) -> NDArray[np.float32]:
        """``(1, 3, H, W)`` float32: channel order, ``/255``, ``(x − mean) / std``.

        With one ``std`` for every channel (Loom's files) OpenCV's ``blobFromImage`` does it in
        one pass, about ten times faster than the NumPy expression it equals.
        """
        if np.all(self._std == self._std[0]):
            blob = cv2.dnn.blobFromImage(  # (x − mean) · scale, mean in the input's order
                padded,
                scalefactor=1.0 / (255.0 * float(self._std[0])),
                mean=tuple(255.0 * float(v) for v in self._mean),
                swapRB=self.rgb,
            )
            return np.asarray(blob, np.float32)
        pixels = padded[..., ::-1] if self.rgb else padded
        x = (pixels.astype(np.float32) / 255.0 - self._mean) / self._std
        return np.ascontiguousarray(x.transpose(2, 0, 1)[None], dtype=np.float32)

    def _run(self, bgr: NDArray[np.uint8]) -> tuple[NDArray[np.float32], bool]:
        h, w = bgr.shape[:2]
        ph, pw = -h % self.stride, -w % self.stride
        # mirror padding needs a pad smaller than the image; beyond that pad with zeros
        mode = cv2.BORDER_REFLECT_101 if ph < h and pw < w else cv2.BORDER_CONSTANT
        padded = cv2.copyMakeBorder(bgr, 0, ph, 0, pw, mode, value=(0, 0, 0))
        tensor = self._tensor(np.asarray(padded, np.uint8))
        try:
            (raw,) = self._session.run([self._output], {self._input: tensor})
        except Exception as exc:
            raise ModelError(f"the model failed on a {w}×{h} image: {exc}") from exc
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
            self.output == "auto" and bool(out.min() < 0.0 or out.max() > 1.0)
        )
        return out, is_logit


def _check_arguments(
    stride: int | None, threads: int | None, output: str | None, threshold: float | None
) -> None:
    """Arguments named by the caller are checked before the file is even opened."""
    if stride is not None and stride < 1:
        raise ValueError(f"stride must be ≥ 1, got {stride!r}")
    if threads is not None and threads < 1:
        raise ValueError(f"threads must be ≥ 1 or None, got {threads!r}")
    if output is not None and output not in ("auto", "logit", "probability"):
        raise ValueError(f"output must be 'auto', 'logit' or 'probability', got {output!r}")
    if threshold is not None and not 0 < threshold < 1:
        raise ValueError(f"threshold must be within (0, 1), got {threshold!r}")


def _channel_vector(values: Sequence[float], name: str) -> NDArray[np.float32]:
    vec = np.asarray(values, dtype=np.float32).reshape(-1)
    if vec.shape != (3,) or not np.isfinite(vec).all():
        raise ValueError(f"{name} must be 3 finite floats, got {values!r}")
    return vec
