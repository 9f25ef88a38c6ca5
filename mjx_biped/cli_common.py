"""What every command-line entry shares: one-line argument errors, and a quiet end when stdout closes."""

from __future__ import annotations

import argparse
import functools
import os
import sys
from collections.abc import Callable


class OneLineParser(argparse.ArgumentParser):
    """argparse whose errors are one line on stderr (``error: ...``, exit 2), like every other input error."""

    def error(self, message: str):
        self.exit(2, f"error: {message} (see {self.prog} --help)\n")


def whole_count(text: str) -> int:
    """An argparse type for counts such as env steps: an integer written plainly or as ``130e6`` (what the seed
    studies take), refused when it is not whole."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value.is_integer():
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number")
    return int(value)


def closed_stdout_ends_quietly(main: Callable[..., int]) -> Callable[..., int]:
    """A reader that stops early (``| head``) ends the command with 141, as it would a Unix tool, not a traceback."""

    @functools.wraps(main)
    def run(*args, **kwargs) -> int:
        try:
            rc = main(*args, **kwargs)
            sys.stdout.flush()
            return rc
        except BrokenPipeError:
            # Python would hit the closed pipe again when it flushes stdout at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 141  # 128 + SIGPIPE: what the shell reports for a tool the pipe stopped

    return run
