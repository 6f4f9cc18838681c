"""A command's output files, written all together: ``bench site`` and ``bench compare`` (one implementation).

The caller renders every file in memory first; :func:`write_files` writes them into a temporary folder next
to DIR and only then moves each into DIR (:func:`os.replace`, atomic on one file system). A failure before
that leaves DIR as it was: nothing half-written.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path

from bench.errors import BadInput


def write_files(out_dir: Path, files: Mapping[str, str | bytes]) -> list[Path]:
    """Write ``files`` (name -> text or bytes) into ``out_dir``; returns the paths in ``files``' order."""
    out_dir = Path(out_dir)
    try:
        parent = out_dir.resolve().parent
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.tmp-", dir=parent))
    except OSError as exc:
        raise BadInput(f"--out {str(out_dir)!r}: cannot create the folder: {exc.strerror or exc}") from None
    try:
        for name, content in files.items():
            (tmp / name).write_bytes(content.encode("utf-8") if isinstance(content, str) else content)
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BadInput(f"--out {str(out_dir)!r}: cannot create the folder: {exc.strerror or exc}") from None
        written = []
        for name in files:
            os.replace(tmp / name, out_dir / name)
            written.append(out_dir / name)
        return written
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
