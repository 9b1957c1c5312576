"""Pieces every ``drillstring`` sub-command's argument parser shares.

* :class:`ArgumentParser`: argparse, but a mistake on the command line is
  one line on stderr (``drillstring simulate: error: argument --duration:
  expected a number of seconds, got 'abc'``), exit status 2, no usage text;
* ``type=`` helpers that check an option's value while the command line is
  parsed, so a bad value is reported before any work starts:
  :func:`number` (a numeric option), :func:`output_file` (a file the command
  writes: its directory must exist), :func:`output_dir` (a directory the
  command creates if needed).

Range checks (``--duration`` > 0 ...) stay with the commands; these only
say what kind of value an option takes.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path


class ArgumentParser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose errors are one line: ``PROG: error: MESSAGE``."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def number(unit: str | None = None, *, integer: bool = False):
    """A ``type=`` for a numeric option: ``float`` (``int`` if ``integer``) of its text.

    ``unit`` words the error: ``number("seconds")`` gives "expected a number
    of seconds, got 'abc'".  ``nan``/``inf`` pass as floats, for the
    command's range check to name.
    """
    kind, noun = (int, "an integer") if integer else (float, "a number")
    expected = f"{noun} of {unit}" if unit else noun

    def parse(text: str):
        try:
            return kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None

    parse.__name__ = expected  # argparse's name of the type
    return parse


def _writable(directory: Path) -> bool:
    return os.access(directory, os.W_OK | os.X_OK)


def output_file(text: str) -> str:
    """A ``type=`` for a file the command will write: not a directory, in an existing, writable directory."""
    path = Path(text)
    parent = path.parent
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"cannot write {text!r}: it is a directory")
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"cannot write {text!r}: directory {str(parent)!r} does not exist")
    if not _writable(parent):
        raise argparse.ArgumentTypeError(f"cannot write {text!r}: directory {str(parent)!r} is not writable")
    return text


def output_dir(text: str) -> str:
    """A ``type=`` for a directory the command writes into (created with its parents if missing)."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a directory")
    existing = next(p for p in (path, *path.parents) if p.exists())  # "." or "/" at the latest
    if not existing.is_dir():
        raise argparse.ArgumentTypeError(f"cannot create {text!r}: {str(existing)!r} is not a directory")
    if not _writable(existing):
        raise argparse.ArgumentTypeError(f"cannot write into {text!r}: {str(existing)!r} is not writable")
    return text
