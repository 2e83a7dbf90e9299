"""What the two bag commands (``process_bag``, ``record_sim``) do alike on the command line: a usage
error is one line and exit code 2 (:class:`OneLineParser`); a failure is one line on stderr,
``PROG: error: ...``, and exit code 1, or 130 when interrupted (Ctrl-C, SIGINT), 143 when
terminated (SIGTERM), having written nothing (:func:`reporting_failure`).

Why one line: these commands run in scripts and CI logs, where the line that says what is wrong
must be the one that is seen; a traceback is for a bug, never for a bad input.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import typing
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line (``prog: error: ...``, exit 2)."""

    def error(self, message: str) -> typing.NoReturn:
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see --help)\n")


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread as Ctrl-C's KeyboardInterrupt is, so that every clean-up
    an interruption runs (the output bag's temporary directory removed, the step worker ended)
    runs for it too. A worker process forked inside :func:`reporting_failure` inherits the
    handler, and ends by the same path when its parent terminates it."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated


@dataclass
class Failure:
    """The exit code a ``with reporting_failure(...)`` block ended with: 0 if it did not fail."""

    exit_code: int = 0


@contextmanager
def reporting_failure(prog: str, expected: tuple[type[Exception], ...], one_line: bool = True,
                      kept: str = "no output written") -> Iterator[Failure]:
    """Run the ``with`` block; an ``expected`` error or an ``OSError`` becomes one line on stderr
    and exit code 1, Ctrl-C (SIGINT) exit code 130, SIGTERM exit code 143 (128 + the signal, as a
    shell reports a process the signal ended); the outputs are written only at the end, so an
    interrupted or terminated run leaves none. Anything else is a bug and raises.

    ``one_line``: the error's message with its line breaks and runs of spaces made single spaces
    (``record_sim`` does so; ``process_bag`` prints its messages as they are, which for a YAML
    syntax error in its parameter file are several lines). ``kept``: what an interruption leaves,
    said after it (``sins-ukf-fleet`` keeps the bags it finished).
    """
    failure = Failure()
    main_thread = threading.current_thread() is threading.main_thread()  # signal() works there only
    previous = signal.signal(signal.SIGTERM, _terminate) if main_thread else None
    try:
        yield failure
    except expected as error:
        message = " ".join(str(error).split()) if one_line else str(error)
        print(f"{prog}: error: {message}", file=sys.stderr)
        failure.exit_code = 1
    except OSError as error:
        print(f"{prog}: error: {error.filename or ''}: {error.strerror or error}", file=sys.stderr)
        failure.exit_code = 1
    except Terminated:
        print(f"{prog}: terminated (SIGTERM); {kept}", file=sys.stderr)
        failure.exit_code = 128 + signal.SIGTERM
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; {kept}", file=sys.stderr)
        failure.exit_code = 130
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
