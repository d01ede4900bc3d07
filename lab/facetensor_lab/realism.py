"""How simulated expressions compare with real ones: size, symmetry, where they move.

Every figure is over a set of face-area vertices (``vertices``: the ones the
real mask covers, so simulated and real are measured on the same skin) and
in mm. A displacement field is (n, 3) in cm on the ICT topology.

- ``mean_mm`` / ``p95_mm``: per-vertex displacement length;
- ``asymmetry_mm``: mean |d - mirror(d)| (``facetensor.data.mirror``) over the
  vertices whose mirror partner is in the set too: 0 for a symmetric
  expression, twice ``mean_mm`` for one that moves one side only;
- ``share``: the part of the summed displacement length in each region of
  ``REGIONS`` (forehead, brows and eyes, nose, cheeks, mouth, chin and jaw).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from facetensor.data.mirror import MirrorMap, mirror_field
from facetensor.units import MM_PER

REGIONS = ("forehead", "brows_eyes", "nose", "cheeks", "mouth", "chin_jaw")
# Bounds in the ICT neutral's frame (cm: x to the subject's left, y up), from its 68 landmarks:
# brows y 5.2-6.3, eyes 3.1-3.9, nose |x| <= 1.25 and y -1.2-3.7, mouth |x| <= 2.5 and y -4.4 - -2.4.
FOREHEAD_Y, EYES_Y, CHIN_Y = 6.3, 2.6, -4.4
NOSE_X, NOSE_Y = 1.7, -1.6
MOUTH_X, MOUTH_Y = 3.0, (-4.9, -1.8)


def region_labels(neutral: np.ndarray) -> np.ndarray:
    """(n,) index into ``REGIONS`` for each vertex of the ICT neutral (cm)."""
    x, y = neutral[:, 0], neutral[:, 1]
    lab = np.full(len(neutral), REGIONS.index("cheeks"))
    lab[y < CHIN_Y] = REGIONS.index("chin_jaw")
    lab[(np.abs(x) < MOUTH_X) & (y > MOUTH_Y[0]) & (y < MOUTH_Y[1])] = REGIONS.index("mouth")
    lab[(np.abs(x) < NOSE_X) & (y >= NOSE_Y) & (y <= EYES_Y)] = REGIONS.index("nose")
    lab[y > EYES_Y] = REGIONS.index("brows_eyes")
    lab[y > FOREHEAD_Y] = REGIONS.index("forehead")
    return lab


@dataclass(frozen=True)
class ExpressionStats:
    name: str
    mean_mm: float
    p95_mm: float
    asymmetry_mm: float
    share: dict   # region -> fraction of the summed displacement length

    def row(self) -> str:
        shares = " | ".join(f"{self.share[r] * 100:.0f}" for r in REGIONS)
        return (f"| {self.name} | {self.mean_mm:.2f} | {self.p95_mm:.2f} | {self.asymmetry_mm:.2f} | "
                f"{self.asymmetry_mm / max(self.mean_mm, 1e-12):.2f} | {shares} |")


def table_header() -> list:
    return ["| expression | mean (mm) | p95 (mm) | mirror asymmetry (mm) | asymmetry / mean | "
            + " | ".join(f"{r.replace('_', ' & ')} %" for r in REGIONS) + " |",
            "|---|---|---|---|---|" + "---|" * len(REGIONS)]


def expression_stats(name: str, displacement: np.ndarray, vertices: np.ndarray, mirror: MirrorMap,
                     labels: np.ndarray, units: str = "cm") -> ExpressionStats:
    """The figures of one displacement field (n, 3) over ``vertices`` (bool mask or indices)."""
    d = np.asarray(displacement, np.float64)
    keep = np.zeros(len(d), bool)
    keep[vertices] = True
    paired = keep & keep[mirror.partner]
    mm = MM_PER[units]
    length = np.linalg.norm(d, axis=1) * mm
    asym = np.linalg.norm(d - mirror_field(d, mirror), axis=1) * mm
    total = length[keep].sum()
    share = {r: float(length[keep & (labels == i)].sum() / total) if total > 0 else 0.0
             for i, r in enumerate(REGIONS)}
    return ExpressionStats(name, float(length[keep].mean()), float(np.percentile(length[keep], 95)),
                           float(asym[paired].mean()), share)


def mean_stats(name: str, stats: list) -> ExpressionStats:
    """The mean of several faces' figures (e.g. one emotion over the simulated subjects)."""
    def avg(attr):
        return float(np.mean([getattr(x, attr) for x in stats]))
    return ExpressionStats(name, avg("mean_mm"), avg("p95_mm"), avg("asymmetry_mm"),
                           {r: float(np.mean([x.share[r] for x in stats])) for r in REGIONS})
