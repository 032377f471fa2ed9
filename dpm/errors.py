"""The one exception type that means "the user gave us bad input".

The CLI turns it into a single line on stderr and exit code 2 (docs/architecture.md, Conventions);
anything else is a bug and keeps its traceback.
"""


class InputError(Exception):
    """Bad input: a config key out of range, a missing/truncated artifact, a wrong shape.

    The message must name the key or the file and say what was expected.
    """
