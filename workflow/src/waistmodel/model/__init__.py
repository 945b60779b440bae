"""Stage 3, model: twisting cycles, fourier1 fits, rationality judgments, the averaged waist model
and its feature points (``waistmodel model``, ``waistmodel judge``)."""
