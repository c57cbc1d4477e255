"""Reading images and masks, and what every pipeline does to a mask first.

============  =====================================================================================
``header``    the declared size of an image or ``.npy`` file, read before anything is decoded
``io``        files and uploads → checked arrays: BGR images, binarized masks (binary, soft,
              colour-coded, palette); sizes above a pixel limit refused from the header
``masks``     the mask sources of a station: given, colour, background subtraction ([Topo23]_
              Eq. 2), and the clean-up every source shares (pinholes filled, specks dropped)
``model``     the ``"model"`` source: a segmentation network in ONNX
``clean``     the clean-up with its default sizes by capped flood fills (the same pixels, faster)
``thinning``  the Zhang–Suen thinning [Zha84]_ every skeleton starts from (scikit-image's pixels)
============  =====================================================================================

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
.. [Zha84] T. Y. Zhang and C. Y. Suen, "A fast parallel algorithm for thinning digital
   patterns", Communications of the ACM 27(3):236–239, 1984.
"""

from perception.image.clean import clean_mask_fast
from perception.image.io import (
    BINARY_LEVEL,
    DEFAULT_MAX_PIXELS,
    SOFT_LEVEL,
    EmptyMask,
    ImageSource,
    ImageTooLarge,
    InvalidImage,
    as_bgr,
    binarize,
    check_image_size,
    read_image,
    read_mask,
)
from perception.image.masks import (
    MAX_HOLE_AREA,
    MIN_AREA,
    SBHC_HSV_RANGES,
    HsvRange,
    background_mask,
    clean_mask,
    color_mask,
    given_mask,
)
from perception.image.model import ModelError, OnnxMaskModel
from perception.image.thinning import thin

__all__ = [
    "BINARY_LEVEL",
    "DEFAULT_MAX_PIXELS",
    "MAX_HOLE_AREA",
    "MIN_AREA",
    "SBHC_HSV_RANGES",
    "SOFT_LEVEL",
    "EmptyMask",
    "HsvRange",
    "ImageSource",
    "ImageTooLarge",
    "InvalidImage",
    "ModelError",
    "OnnxMaskModel",
    "as_bgr",
    "background_mask",
    "binarize",
    "check_image_size",
    "clean_mask",
    "clean_mask_fast",
    "color_mask",
    "given_mask",
    "read_image",
    "read_mask",
    "thin",
]
