"""The loader's one-line notes on the command line.

The loader logs to ``hyon.model``: what it corrected, dropped or added
(INFO) and every Drake parser warning (DEBUG, ``--verbose``). The command
line's handler prints each line once and holds them while a model loads, so
a load that ends in an error prints only that error.
"""

from __future__ import annotations

import logging
import sys


class _NotesHandler(logging.Handler):
    """Writes ``hyon: ...`` lines to the sys.stderr of the moment, each line
    once (a sweep loads the same robot many times); while held, keeps them,
    so a load that ends in an error prints that one line."""

    def __init__(self) -> None:
        super().__init__()
        self.held: list[logging.LogRecord] | None = None
        self.printed: set[str] = set()

    def emit(self, record: logging.LogRecord) -> None:
        if self.held is not None:
            self.held.append(record)
            return
        line = f"hyon: {record.getMessage()}"
        if line not in self.printed:
            self.printed.add(line)
            sys.stderr.write(line + "\n")


def _notes_handler() -> _NotesHandler | None:
    return next((h for h in logging.getLogger("hyon").handlers
                 if isinstance(h, _NotesHandler)), None)


def hold_notes() -> None:
    """From now on the notes wait for release_notes (a new load starts)."""
    handler = _notes_handler()
    if handler is not None:
        handler.held = []


def release_notes() -> None:
    """Prints the held notes (the load went through its checks)."""
    handler = _notes_handler()
    if handler is not None and handler.held is not None:
        held, handler.held = handler.held, None
        for record in held:
            handler.emit(record)


def show_notes(verbose: bool = False) -> None:
    """The command line's handler: the loader's one-line notes on stderr,
    and with ``verbose`` every Drake parser warning too."""
    logger = logging.getLogger("hyon")
    handler = _notes_handler()
    if handler is None:
        handler = _NotesHandler()
        logger.addHandler(handler)
    handler.held, handler.printed = None, set()
    logger.setLevel(logging.DEBUG if verbose else logging.INFO)
    logger.propagate = False  # not again through a root handler (pydrake adds one)
