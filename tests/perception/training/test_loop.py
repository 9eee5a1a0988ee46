from __future__ import annotations

import json
from dataclasses import replace

import cv2
import numpy as np
import pytest
import torch
from synthetic_camvid import write_camvid

from sevnav.perception.checkpoint import load_model, save_model
from sevnav.perception.datasets import open_dataset
from sevnav.perception.model import build_segnet
from sevnav.perception.segmenter import Segmenter
from sevnav.perception.training import loop
from sevnav.perception.training.config import TrainConfig
from sevnav.perception.training.data import SegmentationSamples, holdout_mask, parse_dataset_specs
from sevnav.perception.training.sord import driveability_loss
from sevnav.perception.training.state import load_state, save_state

SIZE = (32, 64)


@pytest.fixture(autouse=True)
def _one_torch_thread():
    # tiny models: one thread is faster, and the test machine's cores are shared
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def camvid(tmp_path_factory):
    root = tmp_path_factory.mktemp("camvid")
    write_camvid(root, "train", 12, seed=0)
    write_camvid(root, "val", 4, seed=1)
    return root


_FOLDER_MAPPING = """classes:
  - {value: 0, level: 1, name: wall}
  - {value: 1, level: 3, name: track}
  - {value: 2, level: 2, name: grass}
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A ``folder`` dataset with 3 classes of its own (not CamVid's), splits train and val."""
    root = tmp_path_factory.mktemp("folder")
    (root / "mapping.yaml").write_text(_FOLDER_MAPPING)
    rng = np.random.default_rng(3)
    for split, n in (("train", 6), ("val", 2)):
        (root / "images" / split).mkdir(parents=True)
        (root / "labels" / split).mkdir(parents=True)
        for i in range(n):
            label = np.zeros((40, 80), np.uint8)
            label[int(rng.integers(15, 25)) :] = 1
            label[30:, : int(rng.integers(10, 30))] = 2
            gray = np.clip(label * 70.0 + 40 + rng.normal(0, 5, label.shape), 0, 255)
            image = np.repeat(gray.astype(np.uint8)[..., None], 3, axis=2)
            cv2.imwrite(str(root / "images" / split / f"g{i}.png"), image)
            cv2.imwrite(str(root / "labels" / split / f"g{i}.png"), label)
    return root


def test_the_package_exports_the_loop_and_its_config():
    from sevnav.perception import training

    assert training.__all__ == ["TrainConfig", "TrainResult", "train"]
    assert training.train is loop.train and training.TrainResult is loop.TrainResult
    assert training.TrainConfig is TrainConfig


def _config(camvid, out, **kw):
    base = dict(
        datasets=parse_dataset_specs([f"camvid:{camvid}:train"]),
        val_datasets=parse_dataset_specs([f"camvid:{camvid}:val"]),
        out_dir=str(out),
        width=0.125,
        input_size=SIZE,
        batch_size=2,
        epochs=1,
        max_steps_per_epoch=3,
        progress=False,
        device="cpu",
    )
    base.update(kw)
    return TrainConfig(**base)


def _class_loss(model, frames):
    samples = SegmentationSamples(
        [frames], [range(len(frames))], target="classes", input_size=SIZE, rgb=False
    )
    batch = [samples[(0, i, -1)] for i in range(len(frames))]
    x = torch.stack([b["image"] for b in batch])
    target = torch.stack([b["target"] for b in batch])
    model.eval()
    with torch.no_grad():
        return float(driveability_loss(model(x), target, soft=False))


def test_one_epoch_lowers_the_loss_on_a_tiny_overfit_set(camvid, tmp_path):
    torch.manual_seed(0)
    init = save_model(tmp_path / "init.pt", build_segnet(11, width=0.125), input_size=SIZE)
    overfit = parse_dataset_specs([f"camvid:{camvid}:train"])
    config = _config(
        camvid,
        tmp_path / "run",
        stage="pretrain",
        init=str(init),
        val_datasets=overfit,
        augment=False,
        batch_size=1,
        lr=1e-2,
        max_steps_per_epoch=None,  # 12 frames, 12 steps
    )
    result = loop.train(config)
    frames = open_dataset("camvid", camvid, split="train")
    before = _class_loss(load_model(init)[0], frames)
    after = _class_loss(load_model(tmp_path / "run" / "last.pt")[0], frames)
    assert after < 0.8 * before
    assert result.history[0]["val_loss"] == pytest.approx(after, rel=1e-5)
    assert result.history[0]["steps"] == 12


def test_run_files_and_metrics_log(camvid, tmp_path):
    result = loop.train(_config(camvid, tmp_path, epochs=2))
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(
        ["best.pt", "best_optimizer.pt", "last.pt", "resume.pt", "metrics.jsonl", "config.json"]
    )
    rows = [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [1, 2]
    for row in rows:
        assert {"train_loss", "val_loss", "val_metrics", "time_s"} <= set(row)
        assert set(row["val_metrics"]) >= {"R", "Rw", "P", "Pw", "MS", "RMSE"}
    best = min(rows, key=lambda r: r["val_loss"])
    assert result.best_epoch == best["epoch"]
    model, info = load_model(tmp_path / "best.pt")
    assert info["meta"]["epoch"] == best["epoch"] and info["meta"]["stage"] == "transfer"
    assert info["config"]["input_size"] == list(SIZE)
    seg = Segmenter.load(tmp_path / "best.pt")
    assert seg.predict(open_dataset("camvid", camvid, split="val")[0].image).levels.shape == (
        40,
        80,
    )
    assert json.loads((tmp_path / "config.json").read_text())["stage"] == "transfer"


def test_resume_after_a_kill_continues_at_the_right_epoch_identically(
    camvid, tmp_path, monkeypatch
):
    straight = loop.train(_config(camvid, tmp_path / "a", epochs=2))

    real = loop._train_epoch
    calls = []

    def killed_in_epoch_2(*args, **kwargs):
        calls.append(args[-1])
        if args[-1] == 2:
            raise KeyboardInterrupt("simulated kill")
        return real(*args, **kwargs)

    monkeypatch.setattr(loop, "_train_epoch", killed_in_epoch_2)
    with pytest.raises(KeyboardInterrupt):
        loop.train(_config(camvid, tmp_path / "b", epochs=2))
    assert load_state(tmp_path / "b" / "resume.pt", kind="resume")["epoch"] == 1
    monkeypatch.setattr(
        loop, "_train_epoch", lambda *a, **k: (calls.append(a[-1]), real(*a, **k))[1]
    )
    resumed = loop.train(_config(camvid, tmp_path / "b", epochs=2, resume=True))
    assert calls == [1, 2, 2], "the resumed run trains epoch 2 only"
    assert resumed.epoch == 2 and [h["epoch"] for h in resumed.history] == [1, 2]
    a = load_state(tmp_path / "a" / "resume.pt", kind="resume")
    b = load_state(tmp_path / "b" / "resume.pt", kind="resume")
    for key in a["model"]:
        assert torch.equal(a["model"][key], b["model"][key]), key
    for pid, slot in a["optimizer"]["state"].items():
        assert torch.equal(slot["exp_avg"], b["optimizer"]["state"][pid]["exp_avg"])
    assert a["best_val_loss"] == b["best_val_loss"] and a["best_epoch"] == b["best_epoch"]
    assert straight.history[1]["val_loss"] == resumed.history[1]["val_loss"]
    lines = (tmp_path / "b" / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(line)["epoch"] for line in lines] == [1, 2]


def test_resume_guards(camvid, tmp_path):
    with pytest.raises(FileNotFoundError, match="resume.pt"):
        loop.train(_config(camvid, tmp_path, resume=True))
    loop.train(_config(camvid, tmp_path))
    with pytest.raises(ValueError, match="already holds a training run"):
        loop.train(_config(camvid, tmp_path))
    with pytest.raises(ValueError, match="loss: 'sord' there, 'onehot' now"):
        loop.train(_config(camvid, tmp_path, loss="onehot", resume=True))
    with pytest.raises(ValueError, match=r"draws: \[1\] there, \[2\] now"):
        loop.train(_config(camvid, tmp_path, draws=(2,), resume=True))


def test_stage_transitions_replace_the_head_and_use_loss_weights(camvid, tmp_path, monkeypatch):
    pre = loop.train(_config(camvid, tmp_path / "pre", stage="pretrain", max_steps_per_epoch=1))
    assert pre.model.num_classes == 11  # CamVid's own classes
    pre_model, _ = load_model(tmp_path / "pre" / "last.pt")

    tiny_lr = 1e-12  # Adam steps of ~1e-12: the encoder must still be the pretrained one
    transfer = loop.train(
        _config(
            camvid, tmp_path / "tr", init=str(tmp_path / "pre" / "last.pt"), lr=tiny_lr, epochs=2
        )
    )
    assert transfer.model.num_classes == 3
    assert transfer.model.classifier.weight.shape[0] == 3
    first = "encoders.0.features.0.weight"
    assert torch.allclose(
        transfer.model.state_dict()[first], pre_model.state_dict()[first], atol=1e-9
    )

    seen = []
    real = loop.driveability_loss

    def spy(logits, target, **kwargs):
        seen.append(kwargs.get("weights"))
        return real(logits, target, **kwargs)

    monkeypatch.setattr(loop, "driveability_loss", spy)
    lw = loop.train(
        _config(camvid, tmp_path / "lw", stage="finetune-lw", init=str(tmp_path / "tr" / "best.pt"))
    )
    assert seen and all(w is not None for w in seen)
    assert all(0.0 <= float(w.min()) and float(w.max()) <= 10.0 for w in seen)
    assert max(float(w.max()) for w in seen) == pytest.approx(10.0)
    # epoch counter and Adam state continue from the transfer model's best epoch
    assert lw.history[0]["epoch"] == transfer.best_epoch + 1
    best_opt = load_state(tmp_path / "tr" / "best_optimizer.pt", kind="optimizer")
    lw_opt = load_state(tmp_path / "lw" / "resume.pt", kind="resume")["optimizer"]
    steps_before = float(best_opt["optimizer"]["state"][0]["step"])
    assert float(lw_opt["state"][0]["step"]) == steps_before + 3


def test_transfer_from_a_level_model_keeps_its_head(camvid, tmp_path):
    torch.manual_seed(0)
    init = save_model(
        tmp_path / "levels.pt", build_segnet(3, width=0.125), input_size=SIZE,
        meta={"outputs": "levels"},
    )  # fmt: skip
    head = load_model(init)[0].classifier.weight.detach().clone()
    run = loop.train(_config(camvid, tmp_path / "cont", init=str(init), lr=1e-12, epochs=1))
    assert torch.allclose(run.model.classifier.weight.detach().cpu(), head, atol=1e-9)


def test_finetune_lw_rejects_a_model_that_is_not_3_level(camvid, tmp_path):
    init = save_model(tmp_path / "m.pt", build_segnet(11, width=0.125), input_size=SIZE)
    with pytest.raises(ValueError, match="3-level"):
        loop.train(_config(camvid, tmp_path / "run", stage="finetune-lw", init=str(init)))
    with pytest.raises(ValueError, match="init"):
        _config(camvid, tmp_path / "run", stage="finetune-lw")


def test_config_rejects_unbalanced_batch_size_small_input_and_width_mismatch(camvid, tmp_path):
    two = parse_dataset_specs([f"camvid:{camvid}:train", f"camvid:{camvid}:val"])
    with pytest.raises(ValueError, match="multiple of the 2 training datasets"):
        _config(camvid, tmp_path, datasets=two, batch_size=3)
    with pytest.raises(ValueError, match="at least 32 px"):
        _config(camvid, tmp_path, input_size=(16, 64))
    init = save_model(tmp_path / "m.pt", build_segnet(3, width=0.25), input_size=SIZE)
    with pytest.raises(ValueError, match="width 0.125 given"):
        loop.train(_config(camvid, tmp_path / "r", init=str(init), width=0.125))
    with pytest.raises(ValueError, match="width 0.5 given"):  # widening would drop Adam's state
        loop.train(_config(camvid, tmp_path / "f", stage="finetune-lw", init=str(init), width=0.5))


def test_a_wider_width_than_the_init_model_widens_it_before_training(camvid, tmp_path):
    torch.manual_seed(0)
    narrow = build_segnet(3, width=0.125, in_channels=3)
    init = save_model(tmp_path / "m.pt", narrow, input_size=SIZE, meta={"outputs": "levels"})
    run = loop.train(
        _config(camvid, tmp_path / "wide", init=str(init), width=0.25, rgb=True, lr=1e-12)
    )
    wide = run.model.cpu().float()
    assert wide.channels == (16, 32, 64, 128, 128) and wide.in_channels == 3
    # at lr 1e-12 the weights are still widen_segnet's: the old kernels, then zero links
    head = wide.classifier.weight.detach()
    torch.testing.assert_close(head[:, :8], narrow.classifier.weight, atol=1e-6, rtol=0)
    assert head[:, 8:].abs().max() < 1e-6
    assert json.loads((tmp_path / "wide" / "config.json").read_text())["resolved"]["width"] == 0.25


def test_two_datasets_one_sample_each_per_step_with_a_holdout(camvid, tmp_path, monkeypatch):
    two = parse_dataset_specs([f"camvid:{camvid}:train", f"camvid:{camvid}:val"])
    sizes = []
    real = loop.driveability_loss

    def spy(logits, target, **kwargs):
        sizes.append(target.shape[0])
        return real(logits, target, **kwargs)

    monkeypatch.setattr(loop, "driveability_loss", spy)
    config = _config(
        camvid,
        tmp_path,
        datasets=two,
        val_datasets=(),
        val_fraction=0.3,
        batch_size=None,  # default with two datasets: one sample of each per step
        max_steps_per_epoch=None,
    )
    result = loop.train(config)
    kept = []
    for split in ("train", "val"):
        frames = open_dataset("camvid", camvid, split=split)
        held = holdout_mask(frames.names, 0.3, salt=f"camvid:{split}")
        kept.append(int((~held).sum()))
        assert result.history[0]["val_loss_per_dataset"].keys() >= (
            {f"camvid:{split}+holdout"} if held.any() else set()
        )
    assert sizes == [2] * min(kept)  # the smaller split decides the epoch length


def test_batchnorm_frames_reestimate_the_statistics_before_validation_without_touching_training(
    camvid, tmp_path
):
    from torch import nn

    from sevnav.perception.batchnorm import reestimate_batchnorm_stats
    from sevnav.perception.training.validation import batchnorm_keys

    plain = loop.train(_config(camvid, tmp_path / "plain", epochs=2))
    fresh = loop.train(_config(camvid, tmp_path / "bn", epochs=2, batchnorm_frames=5))
    a = load_state(tmp_path / "plain" / "resume.pt", kind="resume")["model"]
    b = load_state(tmp_path / "bn" / "resume.pt", kind="resume")["model"]
    stats = ("running_mean", "running_var", "num_batches_tracked")
    weights = [k for k in a if not k.endswith(stats)]
    assert weights and all(torch.equal(a[k], b[k]) for k in weights), "training is unchanged"
    first_var = next(k for k in a if k.endswith("running_var"))
    assert not torch.allclose(a[first_var], b[first_var])

    # the saved statistics are those of 5 unaugmented training frames, in batches of 2
    model, _ = load_model(tmp_path / "plain" / "last.pt")
    frames = open_dataset("camvid", camvid, split="train")
    samples = SegmentationSamples(
        [frames], [range(len(frames))], target="levels", input_size=SIZE, rgb=False
    )
    keys = batchnorm_keys(samples.sizes(), 5)
    assert keys == [(0, p, -1) for p in (0, 3, 6, 8, 11)]
    images = [samples[k]["image"] for k in keys]
    reestimate_batchnorm_stats(
        model, [torch.stack(images[i : i + 2]) for i in range(0, len(images), 2)]
    )
    expected = load_model(tmp_path / "bn" / "last.pt")[0]
    for mine, theirs in zip(model.modules(), expected.modules(), strict=True):
        if isinstance(mine, nn.BatchNorm2d):
            torch.testing.assert_close(mine.running_mean, theirs.running_mean)
            torch.testing.assert_close(mine.running_var, theirs.running_var)
    assert fresh.history[1]["val_loss"] != plain.history[1]["val_loss"]


def test_batchnorm_keys_mix_the_sources_and_cover_each_evenly():
    from sevnav.perception.training.validation import batchnorm_keys

    keys = batchnorm_keys([100, 4, 50], 9)
    assert [k[0] for k in keys] == [0, 1, 2] * 3
    assert [k[1] for k in keys if k[0] == 0] == [0, 50, 99]
    assert all(seed == -1 for *_, seed in keys)
    assert batchnorm_keys([2, 1], 10) == [(0, 0, -1), (1, 0, -1), (0, 1, -1)]
    assert batchnorm_keys([5], 0) == []


def test_pretraining_on_two_class_lists_trains_one_head_each_then_transfers(
    camvid, folder, tmp_path
):
    both = parse_dataset_specs([f"camvid:{camvid}:train", f"folder:{folder}:train"])
    vals = parse_dataset_specs([f"camvid:{camvid}:val", f"folder:{folder}:val"])
    pre = loop.train(
        _config(camvid, tmp_path / "pre", stage="pretrain", datasets=both, val_datasets=vals)
    )
    assert pre.model.num_classes == 11 + 3
    _, info = load_model(tmp_path / "pre" / "last.pt")
    names = info["meta"]["class_names"]
    assert names[0] == "camvid/sky" and names[-3:] == [
        "folder/wall",
        "folder/track",
        "folder/grass",
    ]
    assert 0.0 <= pre.history[0]["val_metrics"]["accuracy"] <= 1.0
    transfer = loop.train(
        _config(
            camvid,
            tmp_path / "tr",
            init=str(tmp_path / "pre" / "last.pt"),
            datasets=both,
            val_datasets=vals,
        )  # fmt: skip
    )
    assert transfer.model.num_classes == 3
    assert set(transfer.history[0]["val_metrics_per_dataset"]) >= {"camvid:val", "folder:val"}


def test_pretraining_refuses_a_validation_split_whose_classes_it_does_not_train(
    camvid, folder, tmp_path
):
    vals = parse_dataset_specs([f"camvid:{camvid}:val", f"folder:{folder}:val"])
    with pytest.raises(ValueError, match="folder:val has classes .* which no training split has"):
        loop.train(_config(camvid, tmp_path, stage="pretrain", val_datasets=vals))


def _confident_teacher(path, level):
    """A 3-level model that answers ``level`` on every pixel, whatever the image."""
    model = build_segnet(3, width=0.125)
    with torch.no_grad():
        model.classifier.weight.zero_()
        model.classifier.bias.copy_(torch.full((3,), -10.0))
        model.classifier.bias[level - 1] = 10.0
    return save_model(path, model, input_size=SIZE)


def test_a_teacher_alone_pulls_the_student_to_its_answer(camvid, tmp_path, monkeypatch):
    teacher = _confident_teacher(tmp_path / "teacher.pt", level=2)
    seen = []
    real = loop.driveability_loss

    def spy(logits, target, **kwargs):
        seen.append((kwargs.get("teacher"), kwargs.get("teacher_weight")))
        return real(logits, target, **kwargs)

    monkeypatch.setattr(loop, "driveability_loss", spy)
    torch.manual_seed(0)
    config = _config(
        camvid,
        tmp_path / "run",
        teacher=str(teacher),
        teacher_weight=1.0,
        lr=1e-2,
        epochs=2,
        max_steps_per_epoch=6,
        cache_dir=str(tmp_path / "cache"),
    )
    result = loop.train(config)
    assert seen and all(t is not None and w == 1.0 for t, w in seen)
    teacher_probs = seen[0][0]
    assert teacher_probs.shape == (2, 3, *SIZE)
    assert float(teacher_probs[:, 1].max()) > 0.99  # "possible" wherever the image is
    assert len(list((tmp_path / "cache").glob("teacher-*"))) == 1  # beside the frame cache
    # CamVid's labels have all three levels; trained on the teacher alone, the student
    # answers "possible" almost everywhere
    seg = Segmenter.from_model(result.model, SIZE, bf16=False)
    levels = np.concatenate(
        [seg.predict(f.image).levels.ravel() for f in open_dataset("camvid", camvid, split="val")]
    )
    assert (levels == 2).mean() > 0.9
    _, info = load_model(tmp_path / "run" / "last.pt")
    assert info["meta"]["teacher"] == str(teacher) and info["meta"]["teacher_weight"] == 1.0
    with pytest.raises(ValueError, match="teacher_weight: 1.0 there, 0.5 now"):
        loop.train(replace(config, teacher_weight=0.5, resume=True))


def test_distillation_settings_are_checked_before_any_work(camvid, tmp_path):
    with pytest.raises(FileNotFoundError, match="teacher model file not found"):
        loop.train(_config(camvid, tmp_path / "a", teacher=str(tmp_path / "missing.pt")))
    assert not (tmp_path / "a").exists()
    teacher = _confident_teacher(tmp_path / "teacher.pt", level=3)
    with pytest.raises(ValueError, match="not in pretrain"):
        _config(camvid, tmp_path / "b", stage="pretrain", teacher=str(teacher))
    for weight in (-0.1, 1.1, float("nan")):
        with pytest.raises(ValueError, match="teacher_weight"):
            _config(camvid, tmp_path / "b", teacher=str(teacher), teacher_weight=weight)
    with pytest.raises(ValueError, match="teacher_temperature"):
        _config(camvid, tmp_path / "b", teacher=str(teacher), teacher_temperature=0.0)


def test_a_run_saved_before_distillation_existed_resumes(camvid, tmp_path):
    loop.train(_config(camvid, tmp_path, epochs=1))
    path = tmp_path / "resume.pt"
    state = load_state(path, kind="resume")
    for key in ("teacher", "teacher_weight", "teacher_temperature", "draws"):
        del state["config"][key]  # as an older version wrote it
    save_state(path, state, kind="resume")
    resumed = loop.train(_config(camvid, tmp_path, epochs=2, resume=True))
    assert [h["epoch"] for h in resumed.history] == [1, 2]


class _ScriptedScorer:
    """A validation scorer whose objective at the n-th validation is scripted."""

    def __init__(self, objectives, dataset="camvid"):
        self.objectives, self.dataset = list(objectives), dataset
        self.validations, self.frames = 0, []

    def covers(self, dataset):
        return dataset == self.dataset

    def reset(self):
        self.validations += 1

    def update(self, split, dataset, levels, logits):
        self.frames.append((self.validations, split, dataset, levels, logits))

    def compute(self):
        return {"objective": self.objectives[self.validations - 1]}


def test_select_costmap_keeps_the_epoch_of_the_lowest_scorer_objective(camvid, tmp_path):
    scorer = _ScriptedScorer([0.9, 0.2, 0.5])
    config = _config(camvid, tmp_path, epochs=3, select="costmap")
    result = loop.train(config, scorer=scorer)
    assert result.best_epoch == 2
    rows = [json.loads(r) for r in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [r["val_grid"]["objective"] for r in rows] == [0.9, 0.2, 0.5]
    assert [r["best"] for r in rows] == [True, True, False]
    _, info = load_model(tmp_path / "best.pt")
    assert info["meta"]["epoch"] == 2
    # every validation frame of the covered split reached the scorer, at the input size
    assert [f[0] for f in scorer.frames] == [1] * 4 + [2] * 4 + [3] * 4
    for _, split, dataset, levels, logits in scorer.frames:
        assert (split, dataset) == ("camvid:val", "camvid")
        assert levels.dtype == np.uint8 and levels.shape == SIZE and levels.max() <= 3
        assert logits.dtype == np.float32 and logits.shape == (3, *SIZE)


def test_a_scorer_beside_rmse_selection_is_recorded_but_does_not_select(camvid, tmp_path):
    scorer = _ScriptedScorer([0.1])
    result = loop.train(_config(camvid, tmp_path, select="rmse"), scorer=scorer)
    assert result.history[0]["val_grid"] == {"objective": 0.1}
    assert result.history[0]["selection_score"] == result.history[0]["val_metrics"]["RMSE"]


def test_select_costmap_needs_a_scorer_that_covers_a_validation_split(camvid, tmp_path):
    config = _config(camvid, tmp_path, select="costmap")
    with pytest.raises(ValueError, match="needs a validation scorer"):
        loop.train(config)
    with pytest.raises(ValueError, match=r"no validation split has one \(datasets \['camvid'\]\)"):
        loop.train(config, scorer=_ScriptedScorer([0.1], dataset="ycor"))
    assert not any(tmp_path.iterdir())  # refused before anything was written
    with pytest.raises(ValueError, match="not pretraining classes"):
        _config(camvid, tmp_path, select="costmap", stage="pretrain")
