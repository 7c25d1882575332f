"""Output files: checked before any simulation starts, written atomically.

Every command checks each of its outputs with ``check_output`` (or
``check_output_folder``) before it builds or simulates anything, so a typo
in an output path costs nothing; ``write_output`` then writes one at the
end. An output that must be a new file unless ``--force`` is checked by
``check_new_output`` and written by ``write_new_output``. The rules:

- the folder must exist and take a new file (really tried, so a read-only
  mount or a root user's missing folder is caught as well as permissions);
- the path must not be a folder, a device node, a FIFO or a socket, and not
  one of the run's inputs (the files the loader read: scenario layers, the
  model file; hyon.scenario.loading.LoadedScenario.inputs), or a sweep spec;
- its suffix must name a format the writer can produce;
- ``-`` is standard output, where the option allows it; an empty path
  writes nothing.

A write goes to a temporary file in the target's folder that is renamed
over the target, so an existing file is replaced only by a complete one
and a failed write leaves neither a partial file nor the temporary behind.
A symbolic link is written through: the file it points to is replaced and
the link stays a link.
"""

from __future__ import annotations

import os
import stat
import sys
import tempfile
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from hyon.scenario.errors import ScenarioError, choices

STDOUT = "-"

# What each writer produces, by suffix (without the dot).
REPORT_FORMATS = ("json",)
LOG_FORMATS = ("npz", "csv")
GRAPHVIZ_FORMATS = ("dot",)
HTML_FORMATS = ("html", "htm")
DIAGRAM_FORMATS = ("svg", "png", "pdf", "dot")


def plot_formats() -> tuple[str, ...]:
    """The file types matplotlib's Agg canvas can write here."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    return tuple(sorted(FigureCanvasAgg(Figure()).get_supported_filetypes()))


class OutputError(ScenarioError):
    """An output that cannot be written (one line: option, path, why)."""


@dataclass(frozen=True)
class Output:
    """A checked output: the option that named it, the path as given and the
    format its suffix picks (``stdout``: the path was ``-``)."""

    option: str
    path: str
    format: str

    @property
    def stdout(self) -> bool:
        return self.path == STDOUT


def _label(option: str, path: str) -> str:
    return f"{option} {path!r}" if not path or path != path.strip() else f"{option} {path}"


def _kind(mode: int) -> str | None:
    """What a non-regular file is, or None for a regular file."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device node"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _target(path: Path, label: str) -> Path:
    """The file a write to ``path`` lands in (symbolic links followed)."""
    try:
        return Path(os.path.realpath(path, strict=False))
    except (OSError, RuntimeError, ValueError) as e:  # a link loop, a NUL byte
        raise OutputError(f"{label}: {e}") from None


def _same_file(a: Path, b: str | Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def _first_non_folder(path: Path) -> Path:
    """The first ancestor of ``path`` that exists but is not a folder."""
    for parent in reversed(path.parents):
        if parent.exists() and not parent.is_dir():
            return parent
    return path.parent


def _probe_folder(folder: Path, label: str) -> None:
    """Raises OutputError unless a new file can really be made in ``folder``."""
    if not folder.exists():
        raise OutputError(f"{label}: the folder {folder} does not exist")
    if not folder.is_dir():
        raise OutputError(f"{label}: {folder} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".hyon-", suffix=".probe")
    except OSError as e:
        raise OutputError(f"{label}: cannot write in {folder}: {e.strerror}") from None
    os.close(fd)
    os.unlink(probe)


def check_output(path: str | Path | None, option: str, formats: Sequence[str],
                 inputs: Iterable[str | Path] = (), stdout: bool = False,
                 allow_empty: bool = True) -> Output | None:
    """The checked output ``path`` given as ``option``, or None when there is
    nothing to write (no path, or an empty one where ``allow_empty``).

    ``formats``: the suffixes the writer can produce (the first one is used
    for standard output); ``inputs``: files the run reads, never to be
    overwritten; ``stdout``: ``-`` means standard output. Raises OutputError
    with one line naming the option, the path and what is wrong."""
    if path is None:
        return None
    path = str(path)
    label = _label(option, path)
    if not path:
        if allow_empty:
            return None
        raise OutputError(f"{label}: the path is empty")
    if path == STDOUT:
        if not stdout:
            raise OutputError(f"{label}: cannot write to standard output; give a file "
                              f"name ending in {choices('.' + f for f in formats)}")
        return Output(option, path, formats[0])
    if path.endswith(os.sep):
        raise OutputError(f"{label}: names a folder (ends in {os.sep}); give a file name")
    p = Path(path)
    target = _target(p, label)
    try:
        mode = target.stat().st_mode
    except FileNotFoundError:
        mode = None
    except NotADirectoryError:
        raise OutputError(f"{label}: {_first_non_folder(target)} is not a folder") from None
    except OSError as e:
        raise OutputError(f"{label}: {e.strerror}") from None
    if mode is not None:
        kind = _kind(mode)
        if kind is not None:
            raise OutputError(f"{label}: is {kind}, not a regular file; refusing to "
                              "write to it")
        if not os.access(target, os.W_OK):
            raise OutputError(f"{label}: the file is read-only")
        for source in inputs:
            if _same_file(target, source):
                raise OutputError(f"{label}: is an input of this run ({source}); "
                                  "choose another name")
    fmt = p.suffix.lower().lstrip(".")
    if fmt not in formats:
        what = f"unknown format {p.suffix!r}" if p.suffix else "no suffix to pick the format"
        raise OutputError(f"{label}: {what}; valid choices: "
                          f"{choices('.' + f for f in formats)}")
    _probe_folder(target.parent, label)
    return Output(option, path, fmt)


def check_new_output(path: str | Path, option: str, formats: Sequence[str],
                     inputs: Iterable[str | Path] = (), force: bool = False) -> Path:
    """The checked path of an output that must be a new file unless
    ``force``: refused if it is a folder, if its folder does not exist, if it
    exists and ``force`` is not given, and as ``check_output`` refuses one
    (a device, a FIFO, one of ``inputs``, a suffix not in ``formats``)."""
    p = Path(path)
    label = _label(option, str(path))
    if p.is_dir():
        raise OutputError(f"{label}: is a folder; give a file name ending in "
                          f"{choices('.' + f for f in formats)}")
    if not p.resolve().parent.is_dir():
        raise OutputError(f"{label}: the folder does not exist")
    if p.exists() and not force:
        raise OutputError(f"{label}: the file exists; add --force to replace it")
    check_output(path, option, formats, inputs, allow_empty=False)
    return p


def check_output_folder(path: str | Path, option: str, inputs: Iterable[str | Path] = (),
                        create: bool = True, files: Iterable[str] = ()) -> Path:
    """The folder ``path`` for a command's outputs: an existing folder that
    takes new files or (``create``) one that can be made, with its missing
    parents, in the nearest existing folder. ``files``: names the command
    will write in it, each checked as ``check_output`` does (no device, FIFO,
    folder or input at that name). Creates nothing; raises OutputError."""
    folder = Path(path)
    label = _label(option, str(path))
    if not str(path):
        raise OutputError(f"{label}: the path is empty")
    real = _target(folder, label)
    if real.exists():
        if not real.is_dir():
            raise OutputError(f"{label}: is not a folder")
        _probe_folder(real, label)
    elif not create:
        raise OutputError(f"{label}: the folder does not exist")
    else:
        existing = next(p for p in real.parents if p.exists())
        if not existing.is_dir():
            raise OutputError(f"{label}: {existing} is not a folder")
        _probe_folder(existing, label)
    if not real.exists():  # a new folder holds nothing to collide with
        return folder
    inputs = list(inputs)
    for name in files:
        suffix = Path(name).suffix.lower().lstrip(".")
        check_output(folder / name, option, (suffix,), inputs)
    return folder


def check_distinct(outputs: Iterable[Output | None]) -> list[Output]:
    """The outputs that write something; raises OutputError when two name the
    same file or more than one is standard output."""
    seen: list[Output] = []
    for out in outputs:
        if out is None:
            continue
        for other in seen:
            same = (out.stdout and other.stdout) or (
                not out.stdout and not other.stdout
                and os.path.realpath(out.path) == os.path.realpath(other.path))
            if same:
                raise OutputError(f"{_label(out.option, out.path)}: also given as "
                                  f"{other.option}; each output needs its own file")
        seen.append(out)
    return seen


_UMASK = os.umask(0)
os.umask(_UMASK)


def new_file_mode() -> int:
    """The permissions a new file gets here (0o666 less the umask), which a
    temporary file renamed into place must be given: mkstemp makes it 0o600."""
    return 0o666 & ~_UMASK

Writer = Callable[[IO[bytes]], None]


def write_output(path: str | Path, data: str | bytes | Writer, option: str = "") -> None:
    """Writes ``data`` (text, bytes, or a function writing to a binary file)
    to ``path`` atomically, through a symbolic link to its target; ``-`` is
    standard output. Raises OutputError naming ``option`` and the path."""
    path = str(path)
    label = _label(option, path) if option else path
    if path == STDOUT:
        _write_stdout(data, label)
        return
    target = _target(Path(path), label)
    try:
        mode = target.stat().st_mode
    except FileNotFoundError:
        mode = None
    except OSError as e:
        raise OutputError(f"{label}: cannot write: {e.strerror}") from None
    if mode is not None and _kind(mode) is not None:
        raise OutputError(f"{label}: is {_kind(mode)}, not a regular file; refusing to "
                          "write to it")
    permissions = stat.S_IMODE(mode) if mode is not None else new_file_mode()
    tmp = None
    try:
        # a short prefix: the temporary's name must fit where the target's does
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name[:64]}.",
                                   suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            _write_to(f, data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, permissions)
        os.replace(tmp, target)
        tmp = None
    except OSError as e:
        raise OutputError(f"{label}: cannot write: {e.strerror or e}") from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def write_new_output(path: str | Path, data: str | bytes | Writer, option: str,
                     force: bool = False) -> None:
    """Writes ``data`` atomically: with ``force`` as ``write_output`` does,
    without it never replacing a file that appeared since the check (the
    complete file is linked into place, which fails if the name is taken)."""
    if force:
        write_output(path, data, option)
        return
    path = Path(path)
    label = _label(option, str(path))
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.resolve().parent, prefix=f".{path.name[:64]}.",
                                   suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            _write_to(f, data)
        os.chmod(tmp, new_file_mode())
        os.link(tmp, path)
    except FileExistsError:
        raise OutputError(f"{label}: the file exists; add --force to replace it") from None
    except OSError as e:
        raise OutputError(f"{label}: cannot write: {e.strerror or e}") from None
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


def _write_to(f: IO[bytes], data: str | bytes | Writer) -> None:
    if isinstance(data, str):
        f.write(data.encode())
    elif isinstance(data, bytes | bytearray):
        f.write(data)
    else:
        data(f)


def _write_stdout(data: str | bytes | Writer, label: str) -> None:
    try:
        sys.stdout.flush()
        if isinstance(data, str):
            sys.stdout.write(data)
        else:
            _write_to(sys.stdout.buffer, data)
        sys.stdout.flush()
    except BrokenPipeError:  # the reader went away (| head): nothing left to tell it
        try:  # and no second failure when Python flushes stdout at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
    except OSError as e:
        raise OutputError(f"{label}: cannot write: {e.strerror or e}") from None


def write_all(writes: Iterable[tuple[Output | None, Callable[[Output], None]]],
              say: IO[str] | None = None) -> list[str]:
    """Runs each write whose output is set, going on past failures, so one
    full disk or vanished folder loses only its own file; prints ``wrote
    PATH`` to ``say`` after each file written. The failures' one-line
    messages."""
    failed = []
    for out, write in writes:
        if out is None:
            continue
        try:
            write(out)
        except OutputError as e:
            failed.append(str(e))
            continue
        if say is not None and not out.stdout:
            print(f"wrote {out.path}", file=say, flush=True)
    return failed
