"""Labelled dataset readers (torch-free): images, driveability levels and dataset classes.

``open_dataset(name, root, split)`` returns a lazily read ``Sequence[Frame]``; ``DATASETS``
lists the readable datasets (layouts and splits in ``catalog``'s docstring, the ``folder``
mapping schema in ``folder``'s). Class → level tables are in ``tables_urban``,
``tables_mapillary`` and ``tables_offroad``, each with its source.

Convention:
    * ``Frame.image`` ``(H, W, 3)`` uint8 RGB at the label's size.
    * ``Frame.levels`` ``(H, W)`` uint8: 0 void, 1 impossible, 2 possible, 3 preferable.
    * ``Frame.classes`` ``(H, W)`` uint8: dataset class index ``0..num_classes-1``, 255 void.
    * A label value the dataset's table does not know is a ``ValueError`` naming the value,
      the dataset and the file.
"""

from __future__ import annotations

from .catalog import DATASETS, DatasetSpec, open_dataset
from .folder import load_mapping
from .frame import Frame, LabelledDataset, Sample
from .table import IMPOSSIBLE, POSSIBLE, PREFERABLE, VOID, VOID_CLASS, ClassDef, ClassTable

__all__ = [
    "DATASETS",
    "IMPOSSIBLE",
    "POSSIBLE",
    "PREFERABLE",
    "VOID",
    "VOID_CLASS",
    "ClassDef",
    "ClassTable",
    "DatasetSpec",
    "Frame",
    "LabelledDataset",
    "Sample",
    "load_mapping",
    "open_dataset",
]
