"""Training the driveability SegNet: the paper's three stages, resumable, data-parallel.

``sevnav train`` calls :func:`train` with a :class:`TrainConfig`; the inference path
(``model``, ``checkpoint``, ``segmenter``) imports nothing from here. Modules, one concept each:

* :mod:`~sevnav.perception.training.loop`: the stages, the epoch loop, :func:`train`;
* :mod:`~sevnav.perception.training.config`: :class:`TrainConfig`, its checks, the lr schedule;
* :mod:`~sevnav.perception.training.data`: dataset specs, the validation hold-out (also used by
  ``sevnav evaluate --holdout``), samples and balanced cross-dataset batches;
* :mod:`~sevnav.perception.training.augment`: the paper's augmentation (albumentations);
* :mod:`~sevnav.perception.training.sord`: SORD soft labels and the driveability KL loss;
* :mod:`~sevnav.perception.training.frame_cache`: decoded frames as memory-mapped arrays;
* :mod:`~sevnav.perception.training.teacher_targets`: a teacher's probabilities on every
  training frame, computed once, for distillation;
* :mod:`~sevnav.perception.training.setup`: datasets, model, optimizer and resumed state of a run;
* :mod:`~sevnav.perception.training.state`: the run's files (``resume.pt``, metrics log);
* :mod:`~sevnav.perception.training.validation`: validation loss and metrics per epoch;
* :mod:`~sevnav.perception.training.distributed`: the ``torchrun`` process group.
"""

from __future__ import annotations

from sevnav.perception.training.config import TrainConfig
from sevnav.perception.training.loop import TrainResult, train

__all__ = ["TrainConfig", "TrainResult", "train"]
