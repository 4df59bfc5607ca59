"""Print every estimator of demcal.imaging.pile_angle on the stored real piles.

    python tests/data/piles/measure_piles.py
"""

from pathlib import Path

import numpy as np

from demcal.imaging import pile_angle

KEYS = ("angle_of_repose_deg", "area_angle_deg", "footprint_angle_deg",
        "silhouette_angle_deg", "slice_angle_deg")


def main():
    rows = []
    files = sorted(Path(__file__).parent.glob("steel_seed*.npz"))
    for f in files:
        d = np.load(f)
        r = pile_angle(d["sphere_pos"].astype(float), d["sphere_radius"].astype(float))
        rows.append([r.to_dict()[k] for k in KEYS])
    a = np.array(rows)
    print("| estimator | " + " | ".join(f.stem for f in files) + " | mean +- SD |")
    for j, k in enumerate(KEYS):
        print(f"| {k} | " + " | ".join(f"{x:.2f}" for x in a[:, j])
              + f" | {a[:, j].mean():.2f} +- {a[:, j].std(ddof=1):.2f} |")


if __name__ == "__main__":
    main()
