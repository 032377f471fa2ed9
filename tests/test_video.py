"""The test-episode videos of the tiny run (conftest's `project`): one MP4 per test episode of
every scenario and per HRI test subject, one frame per control step of the episode, the size
`dpm.render.video.size` gives, the contact marks where the simulator's contact is; and bad input
(predictions of another recording) refused with one line, exit 2, nothing written."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest
from workflow_helpers import RESULTS, TINY, env_for, tiny_config

from dpm.render.video import HEADER, size
from dpm.scenarios import catalogue

pytestmark = pytest.mark.slow


def _read(path: Path) -> tuple[list[np.ndarray], float]:
    """Every decoded frame (counted by decoding, not from the container's header) and the fps."""
    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened(), path
    fps = cap.get(cv2.CAP_PROP_FPS)
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    return frames, fps


def _videos(project: Path) -> list[tuple[Path, Path, int]]:
    """(video, its episodes file, episode index) for every video the default target makes."""
    cfg = tiny_config(project)
    res = project / RESULTS
    out = [
        (res / f"videos/{sc}/ep{e:02d}.mp4", res / f"data/{sc}/test.npz", e)
        for sc in cfg["scenarios"]
        for e in range(cfg["simulate"]["episodes"]["test"])
    ]
    hri = res / "hri/data/test.npz"
    with np.load(hri) as z:
        subjects = z["subject"].astype(str).tolist()
    return out + [(res / f"videos/hri/{s}.mp4", hri, e) for e, s in enumerate(subjects)]


def _red(frame: np.ndarray) -> bool:
    """The contact frame: the left border of the images red (BGR), through mp4v's loss."""
    b, g, r = frame[HEADER + 20 : -170, 1:3].reshape(-1, 3).mean(axis=0)
    return r > 150 and b < 100 and g < 100


def test_a_video_per_test_episode_with_a_frame_per_step(project):
    videos = _videos(project)
    assert len(videos) == 6 * 2 + 1  # tiny: 6 scenarios x 2 test episodes, 1 HRI test subject
    for video, data, e in videos:
        with np.load(data) as z:
            contact, res, rate = z["contact"][e], z["frame"].shape[-1], float(z["rate_hz"])
        frames, fps = _read(video)
        assert len(frames) == contact.size, video  # = the episode's steps T
        assert frames[0].shape == (size(res)[1], size(res)[0], 3), video
        assert fps == pytest.approx(rate)  # real time: 5 Hz
        side = json.loads(Path(f"{video}.prov.json").read_text())
        assert side["stage"] == "video" and str(video.relative_to(project)) in side["outputs"]
        # the contact mark follows the simulator's contact truth, step by step
        on, off = np.flatnonzero(contact), np.flatnonzero(~contact.astype(bool))
        if on.size:
            assert _red(frames[on[0]]), (video, on[0])
        assert not _red(frames[off[0]]), (video, off[0])


def test_videos_are_outside_the_tables_dag(project):
    res = subprocess.run(
        ["snakemake", "-n", "-F", f"{RESULTS}/tables/test.csv", "--configfile", TINY],
        cwd=project,
        env=env_for(project),
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    assert "rule tables:" in res.stdout and "rule video" not in res.stdout


def _dpm_video(
    project: Path, preds: list[Path], out: list[Path], **evaluate: float
) -> subprocess.CompletedProcess:
    sc = "bar1_ccw"
    cfg = tiny_config(project)
    params = json.dumps({**cfg["evaluate"], **evaluate, "scenarios": catalogue(cfg["scenarios"])})
    argv = ["dpm", "video", "--params", params, "--data", f"{RESULTS}/data/{sc}/test.npz"]
    argv += ["--labels", f"{RESULTS}/labels/{sc}/test.npz", "--predictions", *map(str, preds)]
    argv += ["--out", *map(str, out)]
    return subprocess.run(argv, cwd=project, env=env_for(project), capture_output=True, text=True)


def test_predictions_of_another_length_are_refused_with_one_line(project, tmp_path):
    config = sorted((project / f"{RESULTS}/predictions").iterdir())[0].name
    src = project / f"{RESULTS}/predictions" / config
    val = tmp_path / config / "bar1_cw" / "val.npz"
    test = tmp_path / config / "bar1_ccw" / "test.npz"
    val.parent.mkdir(parents=True)
    test.parent.mkdir(parents=True)
    shutil.copy(src / "bar1_cw" / "val.npz", val)
    with np.load(src / "bar1_ccw" / "test.npz") as z:
        run = {k: z[k] for k in z.files}
    keep = run["t"] < run["t"].max()  # the last window gone: the episodes look a step shorter
    cut = {k: v[keep] if v.ndim and v.shape[0] == keep.size else v for k, v in run.items()}
    np.savez(test, **cut)
    out = [tmp_path / "videos" / f"ep{e:02d}.mp4" for e in range(2)]
    res = _dpm_video(project, [val, test], out)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1, res.stderr[-2000:]
    assert "windows end at step" in lines[0] and "bar1_ccw/test.npz" in lines[0], lines[0]
    assert not any(p.exists() for p in out)
    # the same files, whole, make the videos (the refusal above was the length), here at
    # another playback rate: as many frames, played faster
    shutil.copy(src / "bar1_ccw" / "test.npz", test)
    res = _dpm_video(project, [val, test], out, video_fps=10)
    assert res.returncode == 0, res.stderr[-2000:]
    frames, fps = _read(out[0])
    assert fps == pytest.approx(10) and len(frames) == tiny_config(project)["simulate"]["steps"]


@pytest.mark.parametrize(
    "params, says",
    [
        ('{"video_fps": 0}', "'evaluate.video_fps': 0 is less than or equal to the minimum"),
        ('{"video_fp": 5}', "did you mean 'evaluate.video_fps'"),
    ],
)
def test_a_bad_playback_rate_is_refused_with_one_line(tmp_path, params, says):
    """evaluate.video_fps is checked by the schema before any file is read."""
    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "ep00.mp4"
    argv = ["dpm", "video", "--params", params, "--data", "d.npz", "--labels", "l.npz"]
    argv += ["--predictions", "p.npz", "--out", str(out)]
    res = subprocess.run(argv, cwd=tmp_path, env=env_for(root), capture_output=True, text=True)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and says in lines[0], res.stderr[-2000:]
    assert not out.exists()
