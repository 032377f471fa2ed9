"""dpm.io: atomic, deterministic writers and readers that name the bad file."""

import numpy as np
import pytest

from dpm.errors import InputError
from dpm.io import atomic_path, check_shapes, load_npz, load_safetensors, save_npz, sha256


def test_npz_same_arrays_same_bytes(tmp_path):
    arrays = {"b": np.arange(10, dtype=np.float32), "a": np.ones((2, 3), np.uint8)}
    save_npz(tmp_path / "one.npz", arrays)
    save_npz(tmp_path / "two.npz", dict(reversed(list(arrays.items()))))
    assert sha256(tmp_path / "one.npz") == sha256(tmp_path / "two.npz")
    back = load_npz(tmp_path / "one.npz", {"a": (2, 3), "b": ("N",)})
    np.testing.assert_array_equal(back["b"], arrays["b"])


def test_atomic_write_leaves_nothing_when_the_block_fails(tmp_path):
    target = tmp_path / "out.bin"
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("killed")
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_keeps_the_old_file_until_the_new_one_is_complete(tmp_path):
    target = tmp_path / "out.npz"
    save_npz(target, {"x": np.zeros(3)})
    before = sha256(target)
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"partial")
        raise RuntimeError
    assert sha256(target) == before


def test_truncated_npz_names_the_file(tmp_path):
    p = tmp_path / "data.npz"
    save_npz(p, {"x": np.zeros(1000)})
    p.write_bytes(p.read_bytes()[:50])
    with pytest.raises(InputError, match="data.npz"):
        load_npz(p)


def test_missing_file_and_wrong_shape(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        load_npz(tmp_path / "nope.npz")
    arrays = {"states": np.zeros((2, 5, 28)), "actions": np.zeros((2, 4, 7))}
    with pytest.raises(InputError, match="'actions' has shape"):
        check_shapes(arrays, {"states": ("E", "T", 28), "actions": ("E", "T", 7)}, "x.npz")
    with pytest.raises(InputError, match="missing array 'depth'"):
        check_shapes(arrays, {"depth": ("E", "T", "R", "R")}, "x.npz")


def test_safetensors_rejects_garbage_and_headerless(tmp_path):
    p = tmp_path / "m.safetensors"
    p.write_bytes(b"\x00" * 64)
    with pytest.raises(InputError, match="m.safetensors"):
        load_safetensors(p)
    import torch
    from safetensors.torch import save_file

    save_file({"w": torch.zeros(2)}, str(p))
    with pytest.raises(InputError, match="no 'dpm' header"):
        load_safetensors(p)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_signal_is_refused_with_its_key_and_index(tmp_path, bad):
    states = np.zeros((2, 6, 28), np.float32)
    states[1, 4, 9] = bad  # a joint velocity of episode 1, step 4
    p = tmp_path / "test.npz"
    save_npz(p, {"states": states, "actions": np.zeros((2, 6, 7), np.float32)})
    with pytest.raises(InputError) as err:
        load_npz(p)
    msg = str(err.value)
    assert msg.startswith(f"{p}: array 'states' holds {bad}") and "(1, 4, 9)" in msg
    depth = np.ones((1, 2, 4, 4), np.float16)
    depth[0, 1, 2, 3] = bad
    save_npz(p, {"depth": depth})
    with pytest.raises(InputError, match=r"'depth' holds .* at index \(0, 1, 2, 3\)"):
        load_npz(p)


def test_infinite_label_scores_are_data(tmp_path):
    """A hard contact overflows a label score to +inf by design: not refused."""
    p = tmp_path / "labels.npz"
    save_npz(p, {"score_thesis": np.array([[1.0, np.inf]]), "label": np.ones((1, 2), bool)})
    assert np.isinf(load_npz(p)["score_thesis"]).any()
