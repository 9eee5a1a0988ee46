"""Run ``sevnav train`` under torchrun and keep every rank's final weights (for test_distributed).

Usage: ``python -m torch.distributed.run --nproc_per_node=N ddp_worker.py WEIGHTS_DIR ARGS...``
where ARGS are ``sevnav train`` arguments. Rank r writes ``WEIGHTS_DIR/rank<r>.pt``, outside the
run folder, so the test can check that only rank 0 wrote into the run folder.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import torch

from sevnav.cli.main import main
from sevnav.perception import training

captured = {}
_real_train = training.train


def _capture(config, ctx=None, **kwargs):
    captured["result"] = _real_train(config, ctx, **kwargs)
    return captured["result"]


if __name__ == "__main__":
    weights_dir = Path(sys.argv[1])
    training.train = _capture  # train_command looks train up when it runs
    code = main(["train", *sys.argv[2:]])
    if code == 0:
        state = captured["result"].model.state_dict()
        torch.save(state, weights_dir / f"rank{os.environ['RANK']}.pt")
    sys.exit(code)
