"""The one module that writes output files: all of a run's files land together, or none do.

Every file is first written in full to a hidden temporary file in the output folder, then all are
renamed into place (a rename within one folder is atomic on POSIX). A run that fails before the rename
step leaves no partial file and leaves earlier files unchanged. The earlier files are kept as hidden
hard links until every rename has succeeded: if one fails (an immutable or otherwise locked file), the
renames already done are undone, so the folder holds the earlier run's files, not a mix.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping


class OutputError(ValueError):
    """The output folder cannot be used (bad --out): reported as bad input, exit status 2."""


def prepare_out_dir(out_dir: str | Path) -> Path:
    """Create the output folder if needed and check that it is writable."""
    text = str(out_dir)
    if not text.strip():
        raise OutputError("--out is empty; give a folder (default: gcode_out)")
    if "\0" in text:
        raise OutputError(f"--out {text!r} contains a NUL byte")
    out = Path(out_dir)
    try:
        if out.exists() and not out.is_dir():
            raise OutputError(f"--out {out} is a file, not a folder")
        out = _folder_to_make(out)
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"--out {out} cannot be created: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise OutputError(f"--out {out} is not writable")
    return out


def _folder_to_make(out: Path) -> Path:
    """The folder mkdir should make for ``out``: ``out`` itself, or, where its parent does not resolve
    (a/../b with no a), the normalised path: mkdir of a/../b made the missing a as a side effect (review)."""
    return out if out.parent.exists() else Path(os.path.normpath(out))


@contextlib.contextmanager
def out_dir_for_run(out_dir: str | Path):
    """``prepare_out_dir``, and on an error before anything is written the folders it created are
    removed again, if still empty (user audit: a run that failed in a stage left an empty --out)."""
    missing = []
    try:
        path = Path(os.path.abspath(_folder_to_make(Path(out_dir))))  # the folders mkdir will make
        for folder in (path, *path.parents):
            if folder.exists():
                break
            missing.append(folder)
    except (OSError, TypeError, ValueError):  # a name the system refuses: prepare_out_dir says so
        missing = []
    try:
        yield prepare_out_dir(out_dir)
    except BaseException:
        for folder in missing:  # deepest first
            try:
                folder.rmdir()  # only an empty folder: anything written stays
            except (OSError, ValueError):  # (ValueError: a name with a NUL byte, never made)
                break
        raise


@dataclass(frozen=True)
class _Earlier:
    """What an output file's name held before this write: ``existed``, and ``keep``, a hidden second name
    for that content (None where there was none, or it could not be made)."""

    existed: bool
    keep: Path | None = None


def _keep_earlier(final: Path) -> _Earlier:
    """Keep the content ``final`` holds now under a hidden name: a hard link, or a copy where the file
    system has none (or refuses one, as for an immutable file). Where neither can be made (a file this
    user may not read) it is replaced without a way back, as before rollback existed."""
    if not final.exists():
        return _Earlier(existed=False)
    keep = final.with_name(f".{final.name}.{uuid.uuid4().hex}.old")
    try:
        os.link(final, keep)
    except OSError:
        try:
            shutil.copy2(final, keep)
        except OSError:
            keep.unlink(missing_ok=True)  # a copy that failed part-way (a full disk) leaves nothing behind
            return _Earlier(existed=True)
    return _Earlier(existed=True, keep=keep)


def _put_back(final: Path, earlier: _Earlier) -> bool:
    """Undo one rename: the earlier content back under its name (or no file, if there was none).
    False if that cannot be done; the kept copy then stays where it is."""
    try:
        if earlier.keep is not None:
            os.replace(earlier.keep, final)
            return True
        if not earlier.existed:
            final.unlink(missing_ok=True)
            return True
    except OSError:
        pass
    return False


def _discard(paths) -> None:
    for path in paths:
        if path is not None:
            Path(path).unlink(missing_ok=True)


ENCODE_CHUNK_CHARS = 1 << 24  # write_files encodes text 16 M characters at a time


def write_files(out_dir: str | Path, files: Mapping[str, bytes | str]) -> list[Path]:
    """Write ``files`` (name -> content) into ``out_dir`` atomically as a group; return the paths."""
    out = prepare_out_dir(out_dir)
    for name in files:
        if Path(name).name != name or name.startswith("."):
            raise OutputError(f"output file name {name!r} is not a plain file name")
        if (out / name).is_dir() or (out / name).is_symlink():
            raise OutputError(f"cannot write {out / name}: a folder or link of that name is in the way")
    staged: list[tuple[str, Path]] = []
    try:
        for name, content in files.items():
            fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=out)
            staged.append((tmp, out / name))
            with os.fdopen(fd, "wb") as handle:
                if isinstance(content, str):
                    # a slice at a time: encoded whole, a 0.66 GB G-code text needed a second 0.66 GB
                    for k in range(0, len(content), ENCODE_CHUNK_CHARS):
                        handle.write(content[k:k + ENCODE_CHUNK_CHARS].encode("utf-8"))
                else:
                    handle.write(content)
                handle.flush()
                os.fsync(handle.fileno())
    except OSError as exc:
        for tmp, _ in staged:
            Path(tmp).unlink(missing_ok=True)
        raise OutputError(f"cannot write into {out}: {exc.strerror or exc}") from None
    except BaseException:
        for tmp, _ in staged:
            Path(tmp).unlink(missing_ok=True)
        raise

    # The earlier files are kept under hidden names until every rename has succeeded.
    earlier = [_keep_earlier(final) for _, final in staged]
    done = 0
    try:
        for tmp, final in staged:
            os.chmod(tmp, 0o644)
            os.replace(tmp, final)
            done += 1
    except OSError as exc:
        failed = staged[done][1]
        lost = [(final, e) for (_, final), e in zip(staged[:done], earlier[:done]) if not _put_back(final, e)]
        _discard([e.keep for e in earlier[done:]] + [Path(tmp) for tmp, _ in staged[done:]])
        message = f"cannot write {failed}: {exc.strerror or exc}"
        if not lost:
            raise OutputError(f"{message}; the earlier files are unchanged") from None
        where = ", ".join(f"{final} (earlier content: {e.keep})" if e.keep else str(final) for final, e in lost)
        raise OutputError(f"{message}; already replaced and not restored: {where}") from None
    _discard(e.keep for e in earlier)
    return [final for _, final in staged]
