"""The paper's two landmark sets (Minoi, Gillies & Jupit, section 4) on the ICT
Face Model topology: 33 and 43 points, placed after FACS muscle landmarks and
craniofacial anthropometry (Farkas's points: g, n, prn, sn, al, ch, ls, li,
sl, pg, gn, ex, en).

The paper shows its points only in a figure; these are our placements of the
regions it lists. Points that are among the ICT's 68 Multi-PIE landmarks use
those vertices. The others (glabella, crow's feet, cheeks, nasolabial,
chin...) are the face-area vertex nearest to the surface point in front of
an (x, y) position given in the table's note, in the ICT neutral's
centimetres: x to the subject's left, y up, the face looking along +z. Left
and right are the subject's; every pair is mirror-symmetric.
"""
from __future__ import annotations

from typing import NamedTuple

from ..errors import InputError


class Landmark(NamedTuple):
    """One landmark of a named set: its name, its ICT vertex and why that vertex."""
    name: str
    vertex: int     # index into the ICT topology (face area, 0-9408)
    reason: str


NOSE_TIP = 4857  # ICT vertex of the pronasale (Multi-PIE 30): the registration's crop centre

SET_33 = (
    Landmark("brow_outer_r", 268, "lateral brow: AU2 outer brow raiser, AU4 (Multi-PIE 17)"),
    Landmark("brow_middle_r", 1914, "brow arch: AU1/AU2 raise, AU4 lower (Multi-PIE 19)"),
    Landmark("brow_inner_r", 1401, "medial brow: AU1 inner brow raiser, AU4 corrugator (Multi-PIE 21)"),
    Landmark("brow_inner_l", 3615, "medial brow: AU1, AU4 (Multi-PIE 22)"),
    Landmark("brow_middle_l", 4114, "brow arch: AU1/AU2, AU4 (Multi-PIE 24)"),
    Landmark("brow_outer_l", 2509, "lateral brow: AU2, AU4 (Multi-PIE 26)"),
    Landmark("glabella", 2031, "glabella (g): procerus and corrugator, AU4 (x 0, y 5.3)"),
    Landmark("eye_outer_r", 1507, "exocanthion (ex): orbicularis oculi, AU6/AU7 (Multi-PIE 36)"),
    Landmark("eye_inner_r", 1528, "endocanthion (en) (Multi-PIE 39)"),
    Landmark("eye_inner_l", 3742, "endocanthion (en) (Multi-PIE 42)"),
    Landmark("eye_outer_l", 3721, "exocanthion (ex): AU6/AU7 (Multi-PIE 45)"),
    Landmark("crows_feet_r", 51, "lateral orbicularis oculi, AU6 crow's feet (x -5.5, y 3.2)"),
    Landmark("crows_feet_l", 2292, "lateral orbicularis oculi, AU6 crow's feet (x 5.5, y 3.2)"),
    Landmark("nasion", 978, "nasion (n), upper nose: AU9 nose wrinkler (Multi-PIE 27)"),
    Landmark("nose_tip", NOSE_TIP, "pronasale (prn): anchors the rigid nose (Multi-PIE 30)"),
    Landmark("subnasale", 1147, "subnasale (sn): AU10 upper lip raiser (Multi-PIE 33)"),
    Landmark("alar_r", 1140, "alare (al): AU9/AU11 nose wing (Multi-PIE 31)"),
    Landmark("alar_l", 3360, "alare (al): AU9/AU11 (Multi-PIE 35)"),
    Landmark("nasolabial_r", 404, "nasolabial fold: AU11 deepener, AU12 zygomaticus (x -2.6, y -2.0)"),
    Landmark("nasolabial_l", 2645, "nasolabial fold: AU11, AU12 (x 2.6, y -2.0)"),
    Landmark("mouth_corner_r", 5708, "cheilion (ch): AU12 pull, AU15 depress, AU20 stretch (Multi-PIE 48)"),
    Landmark("mouth_corner_l", 6213, "cheilion (ch): AU12, AU15, AU20 (Multi-PIE 54)"),
    Landmark("upper_lip_centre", 0, "labiale superius (ls): AU10 (Multi-PIE 51)"),
    Landmark("upper_lip_r", 5695, "upper lip, philtral ridge: AU10/AU12 (Multi-PIE 49)"),
    Landmark("upper_lip_l", 6200, "upper lip, philtral ridge: AU10/AU12 (Multi-PIE 53)"),
    Landmark("lower_lip_centre", 5518, "labiale inferius (li): AU16 lower lip depressor (Multi-PIE 57)"),
    Landmark("lower_lip_r", 5841, "lower lip: AU16 (Multi-PIE 59)"),
    Landmark("lower_lip_l", 6346, "lower lip: AU16 (Multi-PIE 55)"),
    Landmark("mentolabial", 7, "sublabiale (sl): AU17 chin raiser (x 0, y -5.2)"),
    Landmark("pogonion", 964, "pogonion (pg), chin: AU17, AU26 jaw drop (x 0, y -6.4)"),
    Landmark("gnathion", 966, "gnathion (gn): the jaw, AU26/AU27 (Multi-PIE 8)"),
    Landmark("cheek_r", 2170, "malar: AU6 cheek raiser, zygomaticus origin (x -3.6, y 0.6)"),
    Landmark("cheek_l", 4363, "malar: AU6 (x 3.6, y 0.6)"),
)

# Set 2: set 1 plus ten more around the mouth and on the cheeks.
SET_43 = SET_33 + (
    Landmark("modiolus_r", 164, "modiolus beside the mouth corner: AU12/AU14/AU20 (x -3.2, y -3.6)"),
    Landmark("modiolus_l", 2405, "modiolus: AU12/AU14/AU20 (x 3.2, y -3.6)"),
    Landmark("infraorbital_r", 1065, "infraorbital cheek: AU6 raise under the eye (x -2.6, y 1.9)"),
    Landmark("infraorbital_l", 3285, "infraorbital cheek: AU6 (x 2.6, y 1.9)"),
    Landmark("buccal_r", 508, "buccal cheek: AU13/AU14 buccinator, cheek bulge (x -4.6, y -2.2)"),
    Landmark("buccal_l", 2749, "buccal cheek: AU13/AU14 (x 4.6, y -2.2)"),
    Landmark("chin_side_r", 455, "depressor anguli / chin side: AU15, AU17 (x -1.4, y -5.4)"),
    Landmark("chin_side_l", 2696, "depressor anguli / chin side: AU15, AU17 (x 1.4, y -5.4)"),
    Landmark("stomion_upper", 5533, "upper inner lip: AU25/AU26 lips parting (Multi-PIE 62)"),
    Landmark("stomion_lower", 5517, "lower inner lip: AU25/AU26 (Multi-PIE 66)"),
)

LANDMARK_SETS = {"33": SET_33, "43": SET_43}

# Not the paper's: zero-displacement anchors for the interpolation. A thin-plate
# spline through face landmarks alone extrapolates its affine part to the rim of
# the face (forehead, temples, under the jaw), where expressions move nothing.
# These are 20 face-area vertices among the 5% that the ICT's 57 expression
# shapes move least (at most 0.96 mm), spread over the rim by farthest-point
# sampling from the top of the forehead. Held still, they keep the field local.
RIM_ANCHORS = (1348, 1393, 1883, 4083, 6574, 6616, 8165, 8172, 8278, 8347,
               8354, 8551, 8604, 8620, 8708, 8893, 8920, 9045, 9113, 9300)


def landmark_indices(name: str) -> list[int]:
    """Vertex indices of a named set ("33" or "43")."""
    if name not in LANDMARK_SETS:
        raise InputError(f"unknown landmark set {name!r}; known: {', '.join(LANDMARK_SETS)}")
    return [lm.vertex for lm in LANDMARK_SETS[name]]
