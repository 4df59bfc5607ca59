"""Angle of repose from a photograph, end to end, headless.

Draws a synthetic photograph of a 28.3 deg pile (noise, clutter, a platform), saves it,
measures it as ``demcal photo angle`` would, and writes the annotated image.

    python examples/photo_angle.py [OUT_DIR]
"""

import os
import sys

import numpy as np
from skimage import io

from demcal.imaging import draw_photo, photo_angle
from demcal.imaging.synthetic import pile_image

out = sys.argv[1] if len(sys.argv) > 1 else "."
os.makedirs(out, exist_ok=True)
photo = os.path.join(out, "synthetic_pile.png")
io.imsave(photo, (pile_image(28.3, noise=0.05, clutter=8, seed=1) * 255).astype(np.uint8),
          check_contrast=False)
res = photo_angle(photo)
for f in res.flanks:
    print(f"{f.label:>5} flank: {f.angle_deg:.2f} deg")
print(f"angle of repose: {res.angle_deg:.2f} deg (drawn at 28.30)")
print("annotated:", draw_photo(photo, res, os.path.join(out, "synthetic_pile_annotated.png")))
