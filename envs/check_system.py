"""What the system must provide before `make install`: checked, with the command that fixes it.

Run by `make install` with the Python that creates the virtual environment (standard library
only, so it runs before anything is installed). Required: Python >= 3.11 with its venv module,
and the EGL / Mesa libraries MuJoCo renders the depth and grayscale frames with offscreen
(MUJOCO_GL=egl, software rendering through Mesa's llvmpipe when there is no GPU). Optional: a C
compiler (the PAM's fused kernels; without one the cells fall back to torch ops).
Exit 0 when everything required is present, 1 otherwise; the last line is the fix.
"""

from __future__ import annotations

import ctypes.util
import glob
import importlib.util
import os
import shutil
import sys

# Where distributions put shared libraries (multiarch folders included), searched one level deep.
LIB_GLOBS = ("/usr/lib", "/usr/lib64", "/usr/lib/*", "/usr/local/lib", "/lib", "/lib64", "/lib/*")
VENV_PACKAGE = (
    f"python3.{sys.version_info[1]}-venv" if sys.version_info >= (3, 11) else "python3.11-venv"
)

# (what, Debian package, probe); a probe returns True when the piece is present.
REQUIRED = [
    ("Python >= 3.11 (make PYTHON=... picks another)", "python3.11", lambda: _python()),
    ("Python's venv and ensurepip", VENV_PACKAGE, lambda: _venv()),
    ("libEGL.so.1 (EGL dispatch)", "libegl1", lambda: _lib("EGL", "libEGL.so.1")),
    ("libOpenGL.so.0 (GL dispatch)", "libopengl0", lambda: _lib("OpenGL", "libOpenGL.so.0")),
    (
        "Mesa's EGL vendor (libEGL_mesa)",
        "libegl-mesa0",
        lambda: _lib("EGL_mesa", "libEGL_mesa.so.0"),
    ),
    ("Mesa's software renderer (swrast_dri.so)", "libgl1-mesa-dri", lambda: _dri()),
]
OPTIONAL = [
    ("a C compiler (cc, gcc or clang; $CC)", "gcc", lambda: _compiler()),
]


def _python() -> bool:
    return sys.version_info >= (3, 11)


def _venv() -> bool:
    return all(importlib.util.find_spec(m) is not None for m in ("venv", "ensurepip"))


def _lib(name: str, soname: str) -> bool:
    if ctypes.util.find_library(name):
        return True
    return any(glob.glob(f"{d}/{soname}*") for d in LIB_GLOBS)


def _dri() -> bool:
    return any(glob.glob(f"{d}/dri/swrast_dri.so") for d in LIB_GLOBS)


def _compiler() -> bool:
    cc = os.environ.get("CC")
    return any(shutil.which(c) for c in ([cc] if cc else []) + ["cc", "gcc", "clang"])


def fix_command(packages: list[str]) -> str:
    if shutil.which("apt-get"):
        sudo = "" if os.geteuid() == 0 else "sudo "
        return f"{sudo}apt-get install -y {' '.join(packages)}"
    names = ", ".join(packages)
    return (
        f"install your system's packages for {names} (Debian's names), or, when Python is what "
        "is missing: conda env create -f envs/dpm.yaml"
    )


def main() -> int:
    missing, optional = [], []
    for what, package, probe in REQUIRED:
        ok = probe()
        print(f"  {'ok     ' if ok else 'MISSING'}  {what}")
        if not ok:
            missing.append(package)
    for what, package, probe in OPTIONAL:
        ok = probe()
        print(f"  {'ok     ' if ok else 'warning'}  {what}{'' if ok else ' (optional)'}")
        if not ok:
            optional.append(package)
    if optional:
        print(f"check_system: optional, for the fast PAM kernels: {fix_command(optional)}")
    if missing:
        print(f"check_system: missing what dpm needs; fix: {fix_command(missing)}", file=sys.stderr)
        return 1
    print("check_system: the system provides everything dpm needs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
