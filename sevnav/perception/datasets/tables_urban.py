"""Class → level tables of the road-scene datasets.

CamVid, IDD-Lite, Cityscapes (also KITTI semantics and ACDC), WildDash 2, BDD100K and IDD.

Levels: 0 void, 1 impossible, 2 possible, 3 preferable. Every level is the paper's token list
(Humblot-Renaux et al., RA-L 2022, code ``glhr/lightning-segnet`` branch ``vap_ral``,
``dataloader.py``) applied to the dataset's official class names; CamVid and IDD-Lite (which the
paper did not use) follow the same token lists applied to their class names.
"""

from __future__ import annotations

from .table import IMPOSSIBLE, POSSIBLE, PREFERABLE, VOID, colour_table, id_table

__all__ = ["BDD", "CAMVID", "CITYSCAPES", "IDD", "IDD_LITE", "WILDDASH"]

X, P, G = IMPOSSIBLE, POSSIBLE, PREFERABLE  # red, yellow, green


# CamVid, 11-class SegNet version: ids and names from the data README (SegNet's
# CamVid/trainannot ids); levels from the data README's suggested mapping.
CAMVID = id_table(
    "camvid",
    [
        (0, "sky", X),
        (1, "building", X),
        (2, "pole", X),
        (3, "road", G),
        (4, "pavement", P),
        (5, "tree", X),
        (6, "sign/symbol", X),
        (7, "fence", X),
        (8, "car", X),
        (9, "pedestrian", X),
        (10, "bicyclist", X),
        (11, "unlabelled", VOID),
    ],
)

# IDD-Lite (IDD 20k lite, level-1 ids): ids and names from the data README; non-drivable groups
# sidewalk, rail track and non-drivable fallback (all "possible" tokens); levels from the README.
IDD_LITE = id_table(
    "idd-lite",
    [
        (0, "drivable", G),
        (1, "non-drivable", P),
        (2, "living things", X),
        (3, "vehicles", X),
        (4, "road-side objects", X),
        (5, "far objects", X),
        (6, "sky", X),
        (255, "ignore", VOID),
    ],
)

# Cityscapes labelIds (cityscapesScripts labels.py); levels: the paper's token lists
# ("ground" → preferable, "static"/"dynamic" → impossible). KITTI semantics and ACDC use the
# same labelIds. License plate (id -1) is never written to labelId PNGs.
_CITYSCAPES_ROWS = [
    (0, "unlabeled", VOID),
    (1, "ego vehicle", VOID),
    (2, "rectification border", VOID),
    (3, "out of roi", VOID),
    (4, "static", X),
    (5, "dynamic", X),
    (6, "ground", G),
    (7, "road", G),
    (8, "sidewalk", P),
    (9, "parking", P),
    (10, "rail track", P),
    (11, "building", X),
    (12, "wall", X),
    (13, "fence", X),
    (14, "guard rail", X),
    (15, "bridge", X),
    (16, "tunnel", X),
    (17, "pole", X),
    (18, "polegroup", X),
    (19, "traffic light", X),
    (20, "traffic sign", X),
    (21, "vegetation", X),
    (22, "terrain", P),
    (23, "sky", X),
    (24, "person", X),
    (25, "rider", X),
    (26, "car", X),
    (27, "truck", X),
    (28, "bus", X),
    (29, "caravan", X),
    (30, "trailer", X),
    (31, "train", X),
    (32, "motorcycle", X),
    (33, "bicycle", X),
]
CITYSCAPES = id_table("cityscapes", _CITYSCAPES_ROWS)

# WildDash 2 (wd_public_02 labels): ids 0–33 as Cityscapes plus five extra classes;
# the paper's token lists.
WILDDASH = id_table(
    "wilddash",
    [
        *_CITYSCAPES_ROWS,
        (34, "pickup", X),
        (35, "van", X),
        (36, "billboard", X),
        (37, "street-light", X),
        (38, "road-marking", G),
    ],
)

# BDD100K 10k sem_seg masks: Cityscapes trainIds 0–18, 255 unknown; the paper's token lists.
BDD = id_table(
    "bdd",
    [
        (0, "road", G),
        (1, "sidewalk", P),
        (2, "building", X),
        (3, "wall", X),
        (4, "fence", X),
        (5, "pole", X),
        (6, "traffic light", X),
        (7, "traffic sign", X),
        (8, "vegetation", X),
        (9, "terrain", P),
        (10, "sky", X),
        (11, "person", X),
        (12, "rider", X),
        (13, "car", X),
        (14, "truck", X),
        (15, "bus", X),
        (16, "train", X),
        (17, "motorcycle", X),
        (18, "bicycle", X),
        (255, "unknown", VOID),
    ],
)

# IDD (full) gtFine labelColors: names and colours from IDD's labels.py in official id order
# (0..39); levels: the paper's token lists ("non-drivable fallback" → possible, "curb" →
# impossible). Shared colours (pole/polegroup, obs-str-bar/fallback background, car/license
# plate, the void classes) have equal levels; such a colour decodes to the first class.
IDD = colour_table(
    "idd",
    [
        ("road", (128, 64, 128), G),
        ("parking", (250, 170, 160), P),
        ("drivable fallback", (81, 0, 81), P),
        ("sidewalk", (244, 35, 232), P),
        ("rail track", (230, 150, 140), P),
        ("non-drivable fallback", (152, 251, 152), P),
        ("person", (220, 20, 60), X),
        ("animal", (246, 198, 145), X),
        ("rider", (255, 0, 0), X),
        ("motorcycle", (0, 0, 230), X),
        ("bicycle", (119, 11, 32), X),
        ("autorickshaw", (255, 204, 54), X),
        ("car", (0, 0, 142), X),
        ("truck", (0, 0, 70), X),
        ("bus", (0, 60, 100), X),
        ("caravan", (0, 0, 90), X),
        ("trailer", (0, 0, 110), X),
        ("train", (0, 80, 100), X),
        ("vehicle fallback", (136, 143, 153), X),
        ("curb", (220, 190, 40), X),
        ("wall", (102, 102, 156), X),
        ("fence", (190, 153, 153), X),
        ("guard rail", (180, 165, 180), X),
        ("billboard", (174, 64, 67), X),
        ("traffic sign", (220, 220, 0), X),
        ("traffic light", (250, 170, 30), X),
        ("pole", (153, 153, 153), X),
        ("polegroup", (153, 153, 153), X),
        ("obs-str-bar-fallback", (169, 187, 214), X),
        ("building", (70, 70, 70), X),
        ("bridge", (150, 100, 100), X),
        ("tunnel", (150, 120, 90), X),
        ("vegetation", (107, 142, 35), X),
        ("sky", (70, 130, 180), X),
        ("fallback background", (169, 187, 214), X),
        ("unlabeled", (0, 0, 0), VOID),
        ("ego vehicle", (0, 0, 0), VOID),
        ("rectification border", (0, 0, 0), VOID),
        ("out of roi", (0, 0, 0), VOID),
        ("license plate", (0, 0, 142), X),
    ],
)
