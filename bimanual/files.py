"""Writing the user's files safely: an output appears whole or not at all, through no link, and
never onto one of the command's own inputs."""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from bimanual.errors import InvalidInputError


@contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """A new temporary file beside ``path``, created exclusively (its name unpredictable, so
    no link planted there is followed), renamed onto ``path`` when the block ends without an
    error (a link at ``path`` is replaced, its target untouched), removed otherwise."""
    path = Path(path)
    descriptor, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".partial")
    os.close(descriptor)
    temporary = Path(name)
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(temporary, 0o666 & ~mask)                  # the mode a plain new file would get
    try:
        yield temporary
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def refuse_overwriting_inputs(output: str | Path, *inputs: str | Path) -> None:
    """InvalidInputError when ``output`` is one of the ``inputs`` (the same file, by any name or
    link), which writing it would destroy."""
    output = Path(output)
    if not output.exists():
        return
    for source in inputs:
        if Path(source).exists() and os.path.samefile(output, source):
            raise InvalidInputError(f"{output}: the output is the input {source}; write it to another file")
