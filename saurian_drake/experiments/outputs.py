"""Where the commands write: checked before a run, written whole or not at all.

`check_output_folder` and `check_output_file` run before any simulation and
raise OutputError naming the option and the path when the target cannot be
written (a file where a folder is wanted, a folder where a file is wanted, a
read-only place). `staged_folder` writes a run's files into a hidden folder
inside the target and moves them in only when every one is written, so that
the folder never mixes two runs; `write_file_atomically` does the same for
one file. `strict_json` is JSON without the bare NaN that strict readers
refuse (NaN and infinities become null).
"""

import contextlib
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

from saurian_drake.errors import SaurianError


class OutputError(SaurianError):
    """An output path cannot be written."""


def _nearest_existing(path: Path) -> Path:
    path = path.absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def _probe(folder: Path, option: str, target: Path) -> None:
    """Creates (and removes) a file in folder: the only check that holds for
    root, ACLs and read-only file systems alike."""
    try:
        with tempfile.TemporaryFile(dir=folder, prefix=".saurian-probe-"):
            pass
    except OSError as e:
        reason = e.strerror or str(e)
        raise OutputError(f"{option} {target}: cannot write in {folder} ({reason})") from None


def check_output_folder(path, option: str = "--output") -> Path:
    """The folder a command will write into, checked before the run.

    It may not exist yet (it is created when the results are written); then
    the nearest folder above it that exists must be writable.
    """
    path = Path(path)
    existing = _nearest_existing(path)
    if not existing.is_dir():
        what = "is a file" if existing == path.absolute() else f"is under the file {existing}"
        raise OutputError(f"{option} {path}: {what}; name a folder")
    _probe(existing, option, path)
    return path


def check_output_file(path, option: str = "--output") -> Path:
    """A file a command will write, checked before the run."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{option} {path}: is a folder; name a file")
    folder = _nearest_existing(path.parent)
    if not folder.is_dir():
        raise OutputError(f"{option} {path}: {folder} is a file, not a folder")
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputError(f"{option} {path}: the file is read-only")
    _probe(folder, option, path)
    return path


@contextlib.contextmanager
def staged_folder(folder, names):
    """Yields a staging folder to write into; on success moves its files into
    `folder`, first removing the files of `names` (the command's own outputs)
    that this run did not write, so none is left from an earlier run.

    On an exception nothing in `folder` changes (an earlier run's results stay
    whole) and the staging folder is removed. Other files in `folder` are
    never touched.
    """
    folder = Path(folder)
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".saurian-staging-", dir=folder))
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        if created and not any(folder.iterdir()):
            folder.rmdir()
        raise
    written = sorted(p.name for p in staging.iterdir())
    # The summary goes last, and the old one first, so that an interrupted
    # move never shows a summary beside another run's files.
    summary = [n for n in written if n.endswith(".json")]
    others = [n for n in written if n not in summary]
    stale = [n for n in names if n not in written]
    for name in summary + stale:
        if (folder / name).is_file():
            (folder / name).unlink()
    for name in others + summary:
        os.replace(staging / name, folder / name)
    staging.rmdir()


def write_file_atomically(path, text: str | bytes) -> Path:
    """Writes text (or bytes) to a temporary file beside path, then renames
    it over path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb" if isinstance(text, bytes) else "w") as f:
            f.write(text)
        # mkstemp makes the file private; give it the mode open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _finite_or_none(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    return value


def strict_json(data, **kwargs) -> str:
    """json.dumps with NaN and ±inf as null (RFC 8259 has no NaN)."""
    return json.dumps(_finite_or_none(data), allow_nan=False, **kwargs)
