"""Label stage: Eq. 3.2-3.4 on hand-computed numbers, tolerant matching, the CLI end to end, and
an external push (MuJoCo xfrc_applied) detected where it acts and nowhere else."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from ddm_fixtures import babble_arrays, trained

from dpm.cli import main as cli_main
from dpm.config import defaults, derive_seed
from dpm.ddm.model import DDM, DDMConfig
from dpm.io import load_npz, save_npz
from dpm.label.report import match_counts, prf
from dpm.label.score import mc_moments, nominal_threshold, score_bound, score_thesis
from dpm.label.stage import babble_thresholds, label_episodes
from dpm.scenarios import catalogue

LABEL = {"mc_passes": 20, "score": "bound", "quantile": 0.995, "tolerance": 1}


def _with_ddm(command: str, small_ddm: dict) -> list[str]:
    """`dpm COMMAND` with LABEL's params, seed 0 and the small DDM: the label stages' args."""
    return [command, "--params", json.dumps(LABEL), "--seed", "0", "--ddm", str(small_ddm["path"])]


def _threshold_argv(small_ddm: dict, small_babble: dict, out) -> list[str]:
    """`dpm label-threshold` on the small DDM and babbling, writing `out`."""
    return [
        *_with_ddm("label-threshold", small_ddm),
        *("--babble", str(small_babble["path"]), "--out", str(out)),
    ]


def test_score_thesis_hand_computed() -> None:
    # r = (exp(1 - 2*0.25), exp(-0.5 - 2*0.04)) = (exp(0.5), exp(-0.58)); A = ||r||
    delta, var = np.array([[1.0, -0.5]]), np.array([[0.25, 0.04]])
    r = np.array([1.6487212707, 0.5598983665])
    assert score_thesis(delta, var)[0] == pytest.approx(np.sqrt((r**2).sum()), rel=1e-9)
    assert score_thesis(delta, var)[0] == pytest.approx(1.741197, rel=1e-6)
    # a perfect, certain prediction: r_i = 1 in every dimension, A = sqrt(P)
    assert score_thesis(np.zeros((1, 28)), np.zeros((1, 28)))[0] == pytest.approx(math.sqrt(28))
    # (3, 0) with Var (1, 0): r = (e, 1)
    assert score_thesis(np.array([[3.0, 0.0]]), np.array([[1.0, 0.0]]))[0] == pytest.approx(
        math.sqrt(math.e**2 + 1)
    )


def test_score_bound_hand_computed() -> None:
    # sigma = (0.5, 0.2): |delta| - 2 sigma = (0, 0.1) -> r = (0, e^0.1 - 1)
    delta, var = np.array([[1.0, -0.5]]), np.array([[0.25, 0.04]])
    assert score_bound(delta, var)[0] == pytest.approx(math.exp(0.1) - 1, rel=1e-9)
    # inside the bound everywhere: exactly zero; the sign of delta does not matter
    assert score_bound(np.array([[0.3, -0.3]]), np.array([[1.0, 1.0]]))[0] == 0.0
    assert score_bound(np.array([[-3.0, 0.0]]), np.array([[1.0, 0.0]]))[0] == pytest.approx(
        math.e - 1
    )
    both = score_bound(np.array([[3.0, -4.0]]), np.array([[0.0, 0.0]]))[0]
    assert both == pytest.approx(math.hypot(math.expm1(3.0), math.expm1(4.0)))


def test_moment_matching_is_eq_3_2() -> None:
    """The batched passes give exactly the population mean and variance of T per-pass outputs."""
    torch.manual_seed(0)
    model = DDM(DDMConfig(hidden=16, depth=1, dropout=0.5))
    x = torch.randn(7, 35)
    passes = 250  # 7 x 250 rows: one chunk of score.MAX_ROWS, so one draw of the masks
    mean, var = mc_moments(model, x, passes=passes, seed=3)
    model.seed_dropout(3)
    model.train()
    with torch.no_grad():
        out = model(x.repeat(passes, 1)).double().reshape(passes, 7, 28)
    assert np.allclose(mean, out.mean(0).numpy())
    assert np.allclose(var, out.var(0, unbiased=False).numpy())
    assert (var > 0).all()  # dropout on: the passes differ


def test_tolerant_matching_is_symmetric() -> None:
    con = np.zeros((1, 12), bool)
    lab = np.zeros((1, 12), bool)
    con[0, [3, 4, 8]] = True
    lab[0, [5, 9, 0]] = True  # 5 is 1 from 4, 9 is 1 from 8, 0 is far from everything
    c = match_counts(lab, con, tol=1)
    assert c == {"labels": 3, "labels_matched": 2, "contacts": 3, "contacts_matched": 2}
    m = prf(c)
    assert m["precision"] == pytest.approx(2 / 3) and m["recall"] == pytest.approx(2 / 3)
    assert match_counts(lab, con, tol=0)["labels_matched"] == 0
    # the last step is not scored (no successor state): a contact there is not counted
    con[0, 11] = True
    assert match_counts(lab, con, tol=1)["contacts"] == 3
    # matches never cross episodes
    two = np.zeros((2, 5), bool)
    two_l = np.zeros((2, 5), bool)
    two[0, 3], two_l[1, 3] = True, True
    assert match_counts(two_l, two, tol=1)["labels_matched"] == 0


def test_nominal_threshold_is_a_high_quantile() -> None:
    score = np.arange(1000, dtype=float)
    assert nominal_threshold(score, 0.995) == 995.0
    assert (score > nominal_threshold(score, 0.995)).mean() == pytest.approx(0.004)


def test_label_cli_and_report(tmp_path, small_babble, small_ddm) -> None:
    """`dpm label` and `dpm label-report` on a split written in the simulator's format."""
    states = small_babble["states"][:40].reshape(2, 20, 28)
    actions = small_babble["actions"][:40].reshape(2, 20, 7)
    contact = np.zeros((2, 20), bool)
    contact[0, 5] = True
    data = tmp_path / "data" / "bar1_cw" / "test.npz"
    save_npz(
        data,
        {"states": states, "actions": actions, "contact": contact, "scenario": np.array("bar1_cw")},
    )
    out = tmp_path / "labels" / "bar1_cw" / "test.npz"
    thr = tmp_path / "labels" / "thresholds.json"
    rc = cli_main(_threshold_argv(small_ddm, small_babble, thr))
    assert rc == 0 and (tmp_path / "labels" / "thresholds.json.prov.json").is_file()
    labels = ("--thresholds", str(thr), "--data", str(data), "--out", str(out))
    rc = cli_main([*_with_ddm("label", small_ddm), *labels])
    assert rc == 0
    lab = load_npz(
        out,
        {
            "score": (2, 20),
            "score_thesis": (2, 20),
            "score_bound": (2, 20),
            "label": (2, 20),
            "mean": (2, 20, 28),
            "var": (2, 20, 28),
        },
    )
    assert (lab["score"] == lab["score_bound"]).all()
    assert not lab["label"][:, -1].any() and (lab["score"][:, -1] == 0).all()
    assert (out.parent / "test.npz.prov.json").is_file()
    table, fig = tmp_path / "labels.csv", tmp_path / "fig.png"
    rc = cli_main(
        [
            "label-report",
            "--params",
            json.dumps({**LABEL, "scenarios": catalogue(defaults()["scenarios"])}),
            "--data",
            str(data),
            "--labels",
            str(out),
            "--table",
            str(table),
            "--figure",
            str(fig),
        ]
    )
    assert rc == 0 and fig.stat().st_size > 1000
    head = table.read_text().splitlines()[0].split(",")
    assert head[:7] == ["score", "scenario", "split", "precision", "recall", "F1", "default"]
    # bad input: one line, exit 2, no output
    rc = cli_main(
        [
            "label",
            "--params",
            json.dumps({**LABEL, "mc_passes": 0}),
            "--seed",
            "0",
            "--ddm",
            str(small_ddm["path"]),
            "--thresholds",
            str(thr),
            "--data",
            str(data),
            "--out",
            str(tmp_path / "x.npz"),
        ]
    )
    assert rc == 2 and not (tmp_path / "x.npz").exists()


def test_threshold_once_gives_what_each_split_computed(
    tmp_path, small_babble, small_ddm, capsys
) -> None:
    """thresholds.json holds exactly the per-variant nominal thresholds (same seed, same MC
    passes), `dpm label` applies them, and a file made with other params is refused."""
    from dpm.ddm.model import load_ddm
    from dpm.label.score import VARIANTS

    model, norm, _ = load_ddm(small_ddm["path"])
    babble = load_npz(small_babble["path"])
    direct = babble_thresholds(model, norm, babble, LABEL, derive_seed(0, "label", "babble_val"))
    thr = tmp_path / "thresholds.json"
    assert (
        cli_main(_threshold_argv(small_ddm, small_babble, thr))
        == 0
    )
    saved = json.loads(thr.read_text())
    assert saved["thresholds"] == direct and set(direct) == set(VARIANTS)
    assert saved["quantile"] == LABEL["quantile"] and saved["mc_passes"] == LABEL["mc_passes"]
    assert saved["n_babble_val"] == int(babble["val"].sum())

    states = small_babble["states"][:40].reshape(2, 20, 28)
    actions = small_babble["actions"][:40].reshape(2, 20, 7)
    data = tmp_path / "test.npz"
    save_npz(data, {"states": states, "actions": actions, "scenario": np.array("bar1_cw")})
    out = tmp_path / "labels.npz"
    args = ["--seed", "0", "--ddm", str(small_ddm["path"]), "--data", str(data)]
    assert (
        cli_main(
            [
                "label",
                "--params",
                json.dumps(LABEL),
                *args,
                "--thresholds",
                str(thr),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    lab = load_npz(out)
    for v in VARIANTS:
        assert float(lab[f"threshold_{v}"]) == direct[v]
        assert (lab[f"label_{v}"] == (lab[f"score_{v}"] > direct[v])).all()
    # another quantile than the file was made with: one line naming the file and key, exit 2
    capsys.readouterr()
    bad = tmp_path / "bad.npz"
    other = json.dumps({**LABEL, "quantile": 0.9})
    assert (
        cli_main(["label", "--params", other, *args, "--thresholds", str(thr), "--out", str(bad)])
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "thresholds.json" in err and "label.quantile" in err
    assert not bad.exists()
    # a thresholds file without a variant's number
    broken = tmp_path / "broken.json"
    broken.write_text(json.dumps({**saved, "thresholds": {"thesis": 1.0}}))
    assert (
        cli_main(
            [
                "label",
                "--params",
                json.dumps(LABEL),
                *args,
                "--thresholds",
                str(broken),
                "--out",
                str(bad),
            ]
        )
        == 2
    )
    assert "broken.json" in capsys.readouterr().err and not bad.exists()


def _push_rollout(push_steps: set[int], steps: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """The periodic policy on the obstacle-free arm with a 60 N push on the forearm during
    `push_steps` (one control step each), applied through MuJoCo's xfrc_applied."""
    from dpm.robot import Arm
    from dpm.simulate.policy import policy_actions

    arm = Arm()
    states = [arm.reset()]
    forearm = arm.body_id("lower_forearm")
    actions = policy_actions(steps - 1)
    for t, a in enumerate(actions):
        arm.data.xfrc_applied[:] = 0.0
        if t in push_steps:
            arm.data.xfrc_applied[forearm, :3] = (0.0, 40.0, -40.0)
        states.append(arm.step(a))
    actions = np.concatenate([actions, np.zeros((1, 7))])
    return np.asarray(states, np.float32)[None], actions.astype(np.float32)[None]


def test_push_is_detected_where_it_acts(small_babble, small_ddm) -> None:
    pushes = {20, 41}
    states, actions = _push_rollout(pushes)
    model, norm = small_ddm["model"], small_ddm["norm"]
    thr = babble_thresholds(model, norm, small_babble, LABEL, mc_seed=0)
    out = label_episodes(model, norm, states, actions, thr, LABEL, seed=1)
    for variant in ("bound", "thesis"):
        labels = set(np.flatnonzero(out[f"label_{variant}"][0]).tolist())
        near = {t + k for t in pushes for k in (-1, 0, 1)}
        # detected at every push (within +-1 step) ...
        assert all(labels & {t - 1, t, t + 1} for t in pushes), (variant, labels)
        # ... and nowhere else
        assert labels <= near, (variant, labels)


@pytest.fixture(scope="module")
def small_ddm(tmp_path_factory) -> dict:
    return trained(str(tmp_path_factory.getbasetemp() / "ddm_fixture"))


@pytest.fixture(scope="module")
def small_babble(small_ddm) -> dict:
    return {**babble_arrays(), "path": small_ddm["babble_path"]}
