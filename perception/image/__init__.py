"""Reading images and masks, and what every pipeline does to a mask first.

``io`` decodes and binarizes files, ``masks`` makes cable masks (given, colour, background,
model), ``clean`` removes specks and holes, ``thinning`` is the Zhang–Suen thinning [Zha84]_
every skeleton starts from.
"""
