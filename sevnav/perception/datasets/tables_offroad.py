"""Class → level tables of the off-road datasets: YCOR, RUGD, TAS500, Freiburg Forest, RELLIS-3D.

Levels: 0 void, 1 impossible, 2 possible, 3 preferable. YCOR, RUGD, TAS500 and Freiburg follow
the paper's token lists (Humblot-Renaux et al., RA-L 2022); the paper did not use RELLIS-3D,
whose levels apply the same token lists to its names
(the three names without a token are marked below).
"""

from __future__ import annotations

from pathlib import Path

from sevnav.errors import InputError

from .table import (
    IMPOSSIBLE,
    POSSIBLE,
    PREFERABLE,
    VOID,
    ClassDef,
    ClassTable,
    colour_table,
    id_table,
)

__all__ = ["FREIBURG", "RELLIS", "RUGD", "RUGD_LEVELS", "TAS500", "YCOR", "rugd_table"]

X, P, G = IMPOSSIBLE, POSSIBLE, PREFERABLE  # red, yellow, green

# YCOR (Yamaha-CMU Off-Road, yamaha_v0): palette index = class, colours of the palette; names
# and levels by the paper's token lists. "puddle" (slippery trail) has no token in the paper's
# lists; it maps to possible, an inferred "between" level.
YCOR = ClassTable(
    "ycor",
    (
        ClassDef("void", VOID, id=0, colour=(255, 255, 255)),
        ClassDef("smooth trail", G, id=1, colour=(178, 176, 153)),
        ClassDef("traversable grass", P, id=2, colour=(128, 255, 0)),
        ClassDef("rough trail", G, id=3, colour=(156, 76, 30)),
        ClassDef("puddle", P, id=4, colour=(255, 0, 128)),
        ClassDef("obstacle", X, id=5, colour=(255, 0, 0)),
        ClassDef("non-traversable low vegetation", X, id=6, colour=(0, 160, 0)),
        ClassDef("high vegetation", X, id=7, colour=(40, 80, 0)),
        ClassDef("sky", X, id=8, colour=(1, 88, 255)),
    ),
)

# RUGD: level per class name (names as in RUGD_annotation-colormap.txt); the paper's token lists
# ("water" → possible).
RUGD_LEVELS: dict[str, int] = {
    "void": VOID,
    "dirt": P,
    "sand": P,
    "grass": P,
    "tree": X,
    "pole": X,
    "water": P,
    "sky": X,
    "vehicle": X,
    "container/generic-object": X,
    "asphalt": G,
    "gravel": G,
    "building": X,
    "mulch": P,
    "rock-bed": X,
    "log": X,
    "bicycle": X,
    "person": X,
    "fence": X,
    "bush": X,
    "sign": X,
    "rock": X,
    "bridge": X,
    "concrete": G,
    "picnic-table": X,
}

# RUGD's official colormap (id, name, colour), used when a copy lacks the colormap file.
_RUGD_COLOURS = [
    (0, "void", (0, 0, 0)),
    (1, "dirt", (108, 64, 20)),
    (2, "sand", (255, 229, 204)),
    (3, "grass", (0, 102, 0)),
    (4, "tree", (0, 255, 0)),
    (5, "pole", (0, 153, 153)),
    (6, "water", (0, 128, 255)),
    (7, "sky", (0, 0, 255)),
    (8, "vehicle", (255, 255, 0)),
    (9, "container/generic-object", (255, 0, 127)),
    (10, "asphalt", (64, 64, 64)),
    (11, "gravel", (255, 128, 0)),
    (12, "building", (255, 0, 0)),
    (13, "mulch", (153, 76, 0)),
    (14, "rock-bed", (102, 102, 0)),
    (15, "log", (102, 0, 0)),
    (16, "bicycle", (0, 255, 128)),
    (17, "person", (204, 153, 255)),
    (18, "fence", (102, 0, 204)),
    (19, "bush", (255, 153, 204)),
    (20, "sign", (0, 102, 102)),
    (21, "rock", (153, 204, 255)),
    (22, "bridge", (102, 255, 255)),
    (23, "concrete", (101, 101, 11)),
    (24, "picnic-table", (114, 85, 47)),
]


def _rugd_from_rows(rows: list[tuple[int, str, tuple[int, int, int]]], source: str) -> ClassTable:
    unknown = [name for _, name, _ in rows if name not in RUGD_LEVELS]
    if unknown:
        raise InputError(
            f"{source}: RUGD class names {unknown} have no driveability level; "
            f"known names: {sorted(RUGD_LEVELS)}"
        )
    return ClassTable(
        "rugd", tuple(ClassDef(n, RUGD_LEVELS[n], id=i, colour=c) for i, n, c in rows)
    )


RUGD = _rugd_from_rows(_RUGD_COLOURS, "built-in RUGD colormap")


def rugd_table(colormap: Path) -> ClassTable:
    """RUGD table from ``RUGD_annotation-colormap.txt`` (lines ``id name R G B``).

    Args:
        colormap: The colormap file; levels come from ``RUGD_LEVELS`` by class name.

    Raises:
        FileNotFoundError: No such file.
        ValueError: A malformed line, or a class name without a level.
    """
    if not colormap.is_file():
        raise FileNotFoundError(f"expected the RUGD colormap file at {colormap}, found none")
    rows: list[tuple[int, str, tuple[int, int, int]]] = []
    for n, line in enumerate(colormap.read_text(encoding="utf-8").splitlines(), start=1):
        parts = line.split()
        if not parts:
            continue
        try:
            i, name, r, g, b = parts
            rows.append((int(i), name, (int(r), int(g), int(b))))
        except ValueError:
            raise InputError(
                f"{colormap}:{n}: expected 'id name R G B', got {line.strip()!r}"
            ) from None
    if not rows:
        raise InputError(f"{colormap}: no 'id name R G B' lines")
    return _rugd_from_rows(rows, str(colormap))


# TAS500 v1.1 label ids (*_labels_ids PNGs); the paper's token lists ("high grass" → possible).
TAS500 = id_table(
    "tas500",
    [
        (0, "asphalt", G),
        (1, "gravel", G),
        (2, "soil", P),
        (3, "sand", P),
        (4, "bush", X),
        (5, "forest", X),
        (6, "low grass", P),
        (7, "high grass", P),
        (8, "misc. vegetation", X),
        (9, "tree crown", X),
        (10, "tree trunk", X),
        (11, "building", X),
        (12, "fence", X),
        (13, "wall", X),
        (14, "car", X),
        (15, "bus", X),
        (16, "sky", X),
        (17, "misc. object", X),
        (18, "pole", X),
        (19, "traffic sign", X),
        (20, "person", X),
        (21, "animal", X),
        (22, "ego vehicle", VOID),
        (255, "undefined", VOID),
    ],
)

# Freiburg Forest GT_color palette; the paper's token lists (white = void, black = obstacle).
FREIBURG = colour_table(
    "freiburg",
    [
        ("void", (255, 255, 255), VOID),
        ("road", (170, 170, 170), G),
        ("grass", (0, 255, 0), P),
        ("vegetation", (102, 102, 51), X),
        ("tree", (0, 60, 0), X),
        ("sky", (0, 120, 255), X),
        ("obstacle", (0, 0, 0), X),
    ],
)

# RELLIS-3D pylon_camera_node_label_id ids: the 20-class ontology of unmannedlab/RELLIS-3D
# (benchmarks/SalsaNext/.../config/labels/rellis.yaml). Levels: the paper's tokens where the
# name is one (dirt, grass, water → possible; asphalt, concrete → preferable; the rest
# impossible); without a token (own choice, by analogy): puddle → possible (as YCOR's puddle),
# mud → possible (as "dirt"/"soil"), rubble → impossible (as "rock"/"rock-bed").
RELLIS = id_table(
    "rellis",
    [
        (0, "void", VOID),
        (1, "dirt", P),
        (3, "grass", P),
        (4, "tree", X),
        (5, "pole", X),
        (6, "water", P),
        (7, "sky", X),
        (8, "vehicle", X),
        (9, "object", X),
        (10, "asphalt", G),
        (12, "building", X),
        (15, "log", X),
        (17, "person", X),
        (18, "fence", X),
        (19, "bush", X),
        (23, "concrete", G),
        (27, "barrier", X),
        (31, "puddle", P),
        (33, "mud", P),
        (34, "rubble", X),
    ],
)
