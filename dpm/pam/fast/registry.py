"""The plain cells the fast path computes, each tied to the code it was written for.

The fast path does not run a cell's `step`: it computes the same equations with its own kernels
(recurrence.py, fused.py, native/gates.c). So it takes a cell only when the cell's class is one
listed here and the class's code, without comments and docstrings, still has the fingerprint it
had when the kernels were checked against it. An edited or subclassed cell, or a new one, runs
its plain step on every machine; tests/test_pam_fast.py fails until the kernels are brought in
line and the fingerprint is updated.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import inspect
import logging
import textwrap

from torch import nn

from dpm.pam import cells

log = logging.getLogger(__name__)

SUPPORTED: dict[type[nn.Module], str] = {
    cells.ConvLSTMCell: "b57c84588a677e11",
    cells.ConvGRUCell: "6d619f06fd303f7b",
}


def fingerprint(cls: type) -> str:
    """sha256 of the class's code without comments and docstrings, and the kernel geometry."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(node, ast.ClassDef | ast.FunctionDef)
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            node.body = body[1:] or [ast.Pass()]
    code = ast.dump(tree) + repr((cells.KERNEL, cells.PAD))
    return hashlib.sha256(code.encode()).hexdigest()[:16]


@functools.cache
def _known(cls: type) -> bool:
    wanted = SUPPORTED.get(cls)
    if wanted is None:
        return False
    if fingerprint(cls) != wanted:
        log.warning(
            "dpm: %s's code is not the code the fast path computes (dpm/pam/fast/registry.py): "
            "it runs its plain step",
            cls.__name__,
        )
        return False
    return True


def supports(cell: nn.Module) -> bool:
    """Whether the fast path computes this cell (its exact class, unedited)."""
    return _known(type(cell))
