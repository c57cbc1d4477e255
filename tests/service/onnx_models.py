"""Tiny ONNX cable segmenters for the service and CLI tests of ``mask_source=model``.

One 1×1 convolution, ``logit = w · RGB + b`` (RGB in 0–1): a colour rule written as a network,
small enough to build in a test with the ``onnx`` package (the dev extra), and read by
:class:`perception.image.model.OnnxMaskModel` as any foreign network is (0–1 RGB, logits).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

needs_onnx = pytest.mark.skipif(
    importlib.util.find_spec("onnx") is None, reason="the onnx package (dev extra) is missing"
)


def colour_model(weights: tuple[float, float, float], bias: float) -> bytes:
    """The ONNX file of ``logit = weights · (R, G, B) + bias``."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    w = numpy_helper.from_array(np.array(weights, np.float32).reshape(1, 3, 1, 1), "w")
    b = numpy_helper.from_array(np.array([bias], np.float32), "b")
    node = helper.make_node("Conv", ["x", "w", "b"], ["y"], kernel_shape=[1, 1])
    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 3, "H", "W"])
    y = helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 1, "H", "W"])
    graph = helper.make_graph([node], "colour", [x], [y], initializer=[w, b])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], ir_version=8)
    onnx.checker.check_model(model)
    return model.SerializeToString()


def save_colour_model(path: Path, weights: tuple[float, float, float], bias: float) -> Path:
    """:func:`colour_model` written to ``path``."""
    path.write_bytes(colour_model(weights, bias))
    return path


def grey_input_model() -> bytes:
    """A valid ONNX file whose input has one channel: no image segmenter."""
    import onnx
    from onnx import TensorProto, helper

    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 1, "H", "W"])
    y = helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 1, "H", "W"])
    graph = helper.make_graph([helper.make_node("Sigmoid", ["x"], ["y"])], "grey", [x], [y])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], ir_version=8)
    onnx.checker.check_model(model)
    return model.SerializeToString()
