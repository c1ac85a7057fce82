"""Output files that are either complete or absent: written beside their final name, renamed
over it once complete."""

from __future__ import annotations

import os
from contextlib import contextmanager
from typing import Iterator


@contextmanager
def replaced_atomically(path: str) -> Iterator[str]:
    """``with replaced_atomically(path) as tmp:`` write ``tmp``; on success it replaces ``path``
    (one rename), on any failure (a full disk) it is removed: no half-written file is ever left
    under ``path``, which keeps what it held before. ``tmp`` lies in the same directory and keeps
    the extension, so writers that take the format from it (matplotlib's savefig) still do."""
    directory, name = os.path.split(os.path.abspath(path))
    stem, extension = os.path.splitext(name)
    tmp = os.path.join(directory, f".{stem}.partial-{os.getpid()}{extension}")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
