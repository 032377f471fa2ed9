"""Reading and writing artifacts: atomic, deterministic, validated.

The rules they keep: docs/architecture.md, Conventions.

Every writer goes through `atomic_path`: the bytes land in a temporary file in the same folder and
are renamed over the target only once complete, so a killed job never leaves a half-written
artifact behind. Every reader checks what it loads and raises `InputError` naming the file.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from dpm.errors import InputError

# Fixed zip timestamp: numpy's savez stamps the wall clock, which breaks byte-identical reruns.
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to `path`; rename it onto `path` only if the block succeeds."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o644)
        os.replace(tmp_path, target)
    finally:
        tmp_path.unlink(missing_ok=True)


def save_npz(path: str | os.PathLike[str], arrays: Mapping[str, Any]) -> None:
    """Write arrays as a compressed .npz, byte-identical for identical arrays."""
    with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asanyarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, buf.getvalue())


def load_npz(
    path: str | os.PathLike[str], shapes: Mapping[str, tuple[int | str, ...]] | None = None
) -> dict[str, np.ndarray]:
    """Load every array of an .npz (no pickle) and check the named keys' shapes.

    `shapes` maps key -> expected shape; an int fixes a dimension, a string names a dimension that
    must agree across keys (e.g. {"states": ("E", "T", 28), "actions": ("E", "T", 7)}).
    """
    p = Path(path)
    if not p.is_file():
        raise unreadable(p, "file not found")
    try:
        with np.load(p, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except Exception as exc:  # zipfile/format errors: truncated or not an npz at all
        raise unreadable(p, f"not a readable .npz file ({type(exc).__name__}: {exc})") from None
    check_finite(arrays, str(p))
    if shapes:
        check_shapes(arrays, shapes, str(p))
    return arrays


# Measured signals and model outputs: a NaN or inf in them is a broken artifact, never data.
# (The label scores may be +inf by design: a hard contact overflows exp(); dpm/label/score.py.)
FINITE_KEYS = ("states", "actions", "next_states", "depth", "frame", "contact_force", "prob")


def check_finite(arrays: Mapping[str, np.ndarray], where: str) -> None:
    """Raise InputError naming the key and first index of a NaN / inf in a FINITE_KEYS array."""
    for key in FINITE_KEYS:
        a = arrays.get(key)
        if a is None or a.dtype.kind not in "fc":
            continue
        bad = ~np.isfinite(a)
        if bad.any():
            index = tuple(int(i) for i in np.argwhere(bad)[0])
            value = a[index] if index else a.item()
            raise InputError(
                f"{where}: array '{key}' holds {value} at index {index}; expected finite values"
            )


def unreadable(path: Path, what: str) -> InputError:
    """The error for a missing or unreadable artifact: names it, and carries it for the CLI to
    add the command that rebuilds it (InputError.artifact)."""
    return InputError(f"{path}: {what}", artifact=path)


def check_shapes(
    arrays: Mapping[str, np.ndarray], shapes: Mapping[str, tuple[int | str, ...]], where: str
) -> None:
    """Raise InputError unless every key exists with the expected (symbolic) shape."""
    dims: dict[str, int] = {}
    for key, want in shapes.items():
        if key not in arrays:
            raise InputError(f"{where}: missing array '{key}'")
        got = arrays[key].shape
        ok = len(got) == len(want)
        for g, w in zip(got, want, strict=False):
            if not ok:
                break
            if isinstance(w, int):
                ok = g == w
            else:
                ok = dims.setdefault(w, g) == g
        if not ok:
            raise InputError(f"{where}: array '{key}' has shape {got}, expected {want}")


def save_json(path: str | os.PathLike[str], obj: Any) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n")


def load_json(path: str | os.PathLike[str]) -> Any:
    p = Path(path)
    try:
        return json.loads(p.read_text())
    except FileNotFoundError:
        raise unreadable(p, "file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise unreadable(p, f"not valid JSON ({exc})") from None


def save_csv(path: str | os.PathLike[str], frame: Any, float_format: str = "%.4f") -> None:
    """Write a pandas DataFrame as CSV (fixed float format, so reruns give the same bytes)."""
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False, float_format=float_format)


def save_figure(path: str | os.PathLike[str], fig: Any, dpi: int = 110) -> None:
    """Save a matplotlib figure as PNG and close it."""
    import matplotlib.pyplot as plt

    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, metadata={"Software": None})
    plt.close(fig)


def save_safetensors(
    path: str | os.PathLike[str], tensors: Mapping[str, Any], header: Mapping[str, Any]
) -> None:
    """Weights in .safetensors (no pickle); `header` (JSON-able) goes in the metadata as 'dpm'."""
    from safetensors.torch import save_file

    meta = {"dpm": json.dumps(header, sort_keys=True, default=_json_default)}
    clean = {k: v.detach().contiguous().cpu() for k, v in sorted(tensors.items())}
    with atomic_path(path) as tmp:
        save_file(clean, str(tmp), metadata=meta)


def load_safetensors(path: str | os.PathLike[str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Return (tensors, header). Loading never runs code: safetensors holds only data."""
    from safetensors import safe_open

    p = Path(path)
    if not p.is_file():
        raise unreadable(p, "file not found")
    try:
        with safe_open(str(p), framework="pt") as f:
            meta = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 (not a dict)
    except Exception as exc:
        raise unreadable(p, f"not a readable .safetensors file ({exc})") from None
    if "dpm" not in meta:
        raise InputError(f"{p}: .safetensors file has no 'dpm' header")
    try:
        header = json.loads(meta["dpm"])
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}: 'dpm' header is not valid JSON ({exc})") from None
    return tensors, header


def sha256(path: str | os.PathLike[str]) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
