"""Checkpoints: every learned model round-trips with its config, normalization and manifest;
missing or damaged files give an error naming them."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from svip.learning.checkpoint import (
    CheckpointError,
    data_hash,
    load_model,
    make_manifest,
    manifest_path,
    read_checkpoint,
    save_checkpoint,
)
from svip.learning.generators import QGenerator, TauGenerator
from svip.learning.policy import BimanualPolicy, PolicyConfig
from svip.learning.policy_data import PolicyObservation
from svip.learning.validator import FeasibilityValidator

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def manifest(**metrics: float) -> dict:
    return make_manifest("svip train --quick", 7, data_hash(np.arange(5)), metrics)


def test_q_generator_round_trip_keeps_weights_normalization_and_manifest(tmp_path) -> None:
    torch.manual_seed(0)
    model = QGenerator()
    model.fit_normalization(torch.randn(50, 24) * 0.3 + 1.0)
    path = save_checkpoint(tmp_path / "q.pt", model, manifest(final_loss=0.12))
    loaded, man = load_model(path, kind="q_generator")
    assert torch.equal(loaded.net.data_mean, model.net.data_mean)
    a = model.sample(4, torch.Generator().manual_seed(1))
    b = loaded.sample(4, torch.Generator().manual_seed(1))
    assert torch.equal(a, b)
    assert man["command"] == "svip train --quick" and man["seed"] == 7
    assert man["metrics"] == {"final_loss": 0.12} and man["kind"] == "q_generator"
    assert man["torch_version"] == torch.__version__ and man["parameters"] > 0
    on_disk = json.loads(manifest_path(path).read_text())
    assert on_disk["data_hash"] == man["data_hash"] == data_hash(np.arange(5))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["q.pt", "q.pt.manifest.json"]


def test_every_model_kind_round_trips(tmp_path) -> None:
    torch.manual_seed(0)
    policy = BimanualPolicy(PolicyConfig(head="regression", horizon=8, execute=4))
    models = [TauGenerator(), FeasibilityValidator(), policy]
    for model in models:
        path = save_checkpoint(tmp_path / f"{model.kind}.pt", model, manifest())
        loaded, _ = load_model(path)
        assert type(loaded) is type(model) and loaded.config == model.config
        for key, value in model.state_dict().items():
            assert torch.equal(loaded.state_dict()[key], value), key
    obs = PolicyObservation(torch.randn(2, 2, 14), torch.randn(2, 2, 64, 3))
    loaded_policy, _ = load_model(tmp_path / "policy.pt", kind="policy")
    assert torch.equal(loaded_policy.predict_chunk(obs), policy.eval().predict_chunk(obs))


def test_overwriting_is_atomic_and_leaves_no_temporary_files(tmp_path) -> None:
    model = FeasibilityValidator()
    path = tmp_path / "sub" / "xi.pt"
    save_checkpoint(path, model, manifest(mae=0.02))
    save_checkpoint(path, model, manifest(mae=0.01))
    assert read_checkpoint(path).manifest["metrics"] == {"mae": 0.01}
    assert sorted(p.name for p in path.parent.iterdir()) == ["xi.pt", "xi.pt.manifest.json"]


def test_missing_damaged_and_foreign_files_name_the_file(tmp_path) -> None:
    missing = tmp_path / "nothing.pt"
    with pytest.raises(CheckpointError, match=r"not found: .*nothing\.pt"):
        load_model(missing)
    path = save_checkpoint(tmp_path / "xi.pt", FeasibilityValidator(), manifest())
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(path.read_bytes()[:200])
    with pytest.raises(CheckpointError, match=r"truncated\.pt: not a readable checkpoint"):
        load_model(truncated)
    garbage = tmp_path / "garbage.pt"
    garbage.write_text("hello")
    with pytest.raises(CheckpointError, match=r"garbage\.pt"):
        read_checkpoint(garbage)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    with pytest.raises(CheckpointError, match=r"foreign\.pt: not an svip learning checkpoint"):
        load_model(foreign)
    with pytest.raises(CheckpointError, match=r"xi\.pt: holds a 'validator' model, expected"):
        load_model(path, kind="policy")
    payload = torch.load(path, weights_only=True)
    payload["config"]["hidden"] = 32  # the weights no longer fit
    torch.save(payload, tmp_path / "mismatch.pt")
    with pytest.raises(CheckpointError, match=r"mismatch\.pt: weights do not fit"):
        load_model(tmp_path / "mismatch.pt")


def test_data_hash_is_stable_and_sensitive() -> None:
    a = np.linspace(0, 1, 10)
    assert data_hash(a) == data_hash(a.copy()) == data_hash(torch.from_numpy(a))
    assert data_hash(a) != data_hash(a.astype(np.float32))
    b = a.copy()
    b[3] += 1e-12
    assert data_hash(a) != data_hash(b)
    assert data_hash(a, a) != data_hash(a)
