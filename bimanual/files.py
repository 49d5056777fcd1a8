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


IMAGE_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")
"""The picture formats the commands write (matplotlib's, by suffix)."""

OUTPUT_OPTIONS = {"output": None, "picture": IMAGE_SUFFIXES, "plot": IMAGE_SUFFIXES, "reuleaux": (".h5", ".hdf5")}
"""The output options of the commands, with the suffixes they take (None: the command's own,
its parser's default ``output_suffixes``)."""


def check_output_path(path: str | Path, suffixes=None, option: str = "--output") -> None:
    """InvalidInputError, before any work, for an output that cannot be written: a folder, in
    a folder that does not exist, or of a suffix the command does not write."""
    path = Path(path)
    if path.is_dir():
        raise InvalidInputError(f"{option} {path}: a folder; give a file name")
    if not path.parent.is_dir():
        raise InvalidInputError(f"{option} {path}: the folder {path.parent} does not exist")
    if suffixes and path.suffix.lower() not in suffixes:
        raise InvalidInputError(f"{option} {path}: write it as {' or '.join(suffixes)}")


def check_output_options(args) -> None:
    """check_output_path for every output option a parsed command line holds."""
    for name, suffixes in OUTPUT_OPTIONS.items():
        value = getattr(args, name, None)
        if value is not None:
            check_output_path(value, suffixes or getattr(args, "output_suffixes", None), f"--{name}")
