"""The one exception type that means "the user gave us bad input".

The CLI turns it into a single line on stderr and exit code 2 (docs/architecture.md, Conventions);
anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import os


class InputError(Exception):
    """Bad input: a config key out of range, a missing/truncated artifact, a wrong shape.

    The message must name the key or the file and say what was expected. `artifact`: the file
    that is missing or unreadable, where a workflow may rebuild it; the CLI, which shows the
    error, then adds the command that does (dpm.recover.rebuild_hint). The low-level readers
    that raise it (dpm.io) need not know the workflow.
    """

    def __init__(self, message: str, artifact: str | os.PathLike[str] | None = None) -> None:
        super().__init__(message)
        self.artifact = artifact
