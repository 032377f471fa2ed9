"""dpm evaluate: the targets of each sample are steps t+1..t+k, for labels and contact truth."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest
from render_synth import evaluated_workspace

from dpm.errors import InputError
from dpm.evaluate import main as evaluate_main
from dpm.evaluate.targets import build_predictions, window_targets
from dpm.io import load_npz, save_npz, sha256


def test_window_targets_are_the_next_k_steps() -> None:
    series = np.arange(2 * 10).reshape(2, 10) % 7 == 0  # [E=2, T=10], an irregular pattern
    episode = np.array([0, 1, 1])
    t = np.array([2, 3, 6])
    got = window_targets(series, episode, t, 3, "x")
    assert got.dtype == np.uint8 and got.shape == (3, 3)
    for n in range(3):
        assert got[n].tolist() == series[episode[n], t[n] + 1 : t[n] + 4].astype(int).tolist()


def test_window_targets_refuse_samples_past_the_episode() -> None:
    series = np.zeros((1, 10), bool)
    window_targets(series, np.array([0]), np.array([6]), 3, "x")  # t = T-1-k: the last valid
    with pytest.raises(InputError, match="t\\+3 <= 9"):
        window_targets(series, np.array([0]), np.array([7]), 3, "x")
    with pytest.raises(InputError, match="episodes outside"):
        window_targets(series, np.array([1]), np.array([0]), 3, "x")


def test_build_predictions_keeps_labels_and_contact_apart() -> None:
    n_ep, steps, k, j = 2, 12, 3, 2
    contact = np.zeros((n_ep, steps), bool)
    contact[0, 6] = contact[1, 9] = True
    label = np.roll(contact, 1, axis=1)  # labels one step after the contact
    ep, t = np.meshgrid(np.arange(n_ep), np.arange(j, steps - k), indexing="ij")
    pred = {"prob": np.full((ep.size, k), 0.5), "episode": ep.ravel(), "t": t.ravel()}
    out = build_predictions(pred, {"contact": contact}, {"label": label}, "x")
    assert out["prob"].dtype == np.float32
    assert set(out) == {
        "prob",
        "label",
        "contact",
        "label_recent",
        "contact_recent",
        "episode",
        "t",
    }
    # sample (0, t=3) sees the contact at step 6 in its 3rd horizon, the label at 7 not at all
    i = int(np.flatnonzero((out["episode"] == 0) & (out["t"] == 3))[0])
    assert out["contact"][i].tolist() == [0, 0, 1] and out["label"][i].tolist() == [0, 0, 0]
    assert out["label"][i + 1].tolist() == [0, 0, 1]
    # steps t-1, t: sample (0, t=7) has the contact at 6 behind it, the label at 7 now
    i7 = int(np.flatnonzero((out["episode"] == 0) & (out["t"] == 7))[0])
    assert out["contact_recent"][i7].tolist() == [1, 0]
    assert out["label_recent"][i7].tolist() == [0, 1]
    assert out["contact"].sum() == 3 * 2 and out["label"].sum() == 3 + 2  # label 10 in ep 1 is cut
    bad = dict(pred, prob=np.full((ep.size, k), np.nan))
    with pytest.raises(InputError, match="NaN"):
        build_predictions(bad, {"contact": contact}, {"label": label}, "x")


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("eval")
    evaluated_workspace(root)
    return root


def test_evaluate_main_stores_the_models_predictions_with_both_targets(workspace: Path) -> None:
    from dpm.pam.inference import load_model, predict

    out = workspace / "predictions" / "ConvLSTM-SA-D" / "bar1_cw" / "test.npz"
    got = load_npz(out)
    data = load_npz(workspace / "data" / "bar1_cw" / "test.npz")
    label = load_npz(workspace / "labels" / "bar1_cw" / "test.npz")["label"]
    n_ep, steps = data["contact"].shape
    j, k = 3, 4
    assert got["prob"].shape == (n_ep * (steps - j - k), k) and got["prob"].dtype == np.float32
    assert got["label"].dtype == np.uint8 and got["contact"].dtype == np.uint8
    assert str(got["config"]) == "ConvLSTM-SA-D" and str(got["scenario"]) == "bar1_cw"
    assert got["t"].min() == j and got["t"].max() == steps - 1 - k
    for n in (0, 5, len(got["t"]) - 1):
        e, t = int(got["episode"][n]), int(got["t"][n])
        assert got["contact"][n].tolist() == data["contact"][e, t + 1 : t + 1 + k].tolist()
        assert got["label"][n].tolist() == label[e, t + 1 : t + 1 + k].tolist()
    # the same probabilities as the inference API itself (batching does not change them)
    model, header = load_model(workspace / "models" / "ConvLSTM-SA-D.safetensors")
    ref = predict(model, header, data, batch_size=256)["prob"]
    np.testing.assert_allclose(got["prob"], ref, rtol=0, atol=1e-6)
    prov = json.loads(Path(f"{out}.prov.json").read_text())
    assert prov["stage"] == "evaluate" and len(prov["inputs"]) == 3


def _args(workspace: Path, out: Path, labels: str = "bar1_cw/test") -> argparse.Namespace:
    return argparse.Namespace(
        params="{}",
        model=str(workspace / "models" / "ConvGRU-F.safetensors"),
        data=[str(workspace / "data" / "bar1_cw" / "test.npz")],
        labels=[str(workspace / "labels" / f"{labels}.npz")],
        out=[str(out)],
        threads=1,
    )


def test_evaluate_is_byte_identical_on_rerun(workspace: Path, tmp_path: Path) -> None:
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    evaluate_main(_args(workspace, a))
    evaluate_main(_args(workspace, b))
    assert sha256(a) == sha256(b)


def test_evaluate_refuses_labels_of_other_episodes(workspace: Path, tmp_path: Path) -> None:
    save_npz(tmp_path / "short.npz", {"label": np.zeros((1, 5), bool)})
    args = _args(workspace, tmp_path / "x.npz")
    args.labels = [str(tmp_path / "short.npz")]
    with pytest.raises(InputError, match="does not match"):
        evaluate_main(args)
    assert not (tmp_path / "x.npz").exists()
