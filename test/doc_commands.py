"""The commands README.md and docs/*.md give, as a reader finds them (the rules are in
test_documented_commands.py's docstring): fenced shell lines, lines after a ``$ `` prompt (with
the error line a console block shows after one), console-script lines of untagged blocks, and
inline ``.venv/bin/...``, ``make ...`` and ``bench/*.py`` spans. Nothing here runs anything."""

from __future__ import annotations

import re
import shlex
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))
CONSOLE_SCRIPTS = dict(re.findall(r'"([\w-]+) = ([\w.]+):\w+"',
                                  (ROOT / "setup.py").read_text(encoding="utf-8")))
"""Console script name -> module, from setup.py's entry_points."""
SHELL_LANGUAGES = ("bash", "sh", "shell")
ERROR_LINE = re.compile(r"^[\w.-]+: error: ")


@dataclass(frozen=True)
class Documented:
    """A command as the docs give it: continuation lines joined, no prompt, no trailing comment."""

    text: str
    where: str  # file:line of its first appearance
    error: str | None = None  # the error line the docs show it printing


def _normalised(text: str) -> str:
    return " ".join(re.sub(r"\s+#.*$", "", text).split())


def _logical_lines(lines: list[str], first_number: int) -> Iterator[tuple[int, str]]:
    """(line number, line) with each backslash-continued line joined to the next."""
    number, pending = first_number, ""
    for offset, line in enumerate(lines):
        if not pending:
            number = first_number + offset
        if line.endswith("\\"):
            pending += line[:-1] + " "
        else:
            yield number, pending + line
            pending = ""


def _block_commands(path: str, language: str, lines: list[str], first_number: int) -> Iterator[Documented]:
    logical = list(_logical_lines(lines, first_number))
    for index, (number, line) in enumerate(logical):
        if line.startswith("$ "):
            output = []
            for _, following in logical[index + 1:]:
                if following.startswith("$ "):
                    break
                output.append(following)
            shown = next((text for text in output if text.strip()), "")
            yield Documented(_normalised(line[2:]), f"{path}:{number}",
                             shown if ERROR_LINE.match(shown) else None)
        elif language in SHELL_LANGUAGES and line.strip() and not line.lstrip().startswith("#"):
            yield Documented(_normalised(line), f"{path}:{number}")
        elif language == "" and line.startswith((".venv/bin/", *(f"{name} " for name in CONSOLE_SCRIPTS))):
            yield Documented(_normalised(line), f"{path}:{number}")


def _inline_command(span: str) -> str | None:
    if span.startswith((".venv/bin/", "make ")):
        return span
    if re.fullmatch(r"bench/\S+\.py( .*)?", span):
        return f".venv/bin/python {span}"
    return None


def _commands_in(doc: Path) -> Iterator[Documented]:
    path = str(doc.relative_to(ROOT))
    lines = doc.read_text(encoding="utf-8").splitlines()
    index = 0
    while index < len(lines):
        fence = re.match(r"^```(\S*)\s*$", lines[index])
        if fence:
            end = next(i for i in range(index + 1, len(lines)) if lines[i].startswith("```"))
            yield from _block_commands(path, fence.group(1), lines[index + 1:end], index + 2)
            index = end + 1
            continue
        for span in re.findall(r"`([^`]+)`", lines[index]):
            command = _inline_command(span)
            if command is not None:
                yield Documented(_normalised(command), f"{path}:{index + 1}")
        index += 1


def documented_commands() -> list[Documented]:
    """Every command of the docs, once each (the first place it appears), in the docs' order."""
    found: dict[str, Documented] = {}
    for doc in DOCS:
        for command in _commands_in(doc):
            found.setdefault(command.text, command)
    return list(found.values())


COMMANDS = documented_commands()


def steps(text: str) -> list[list[str]]:
    """The ``&&``-separated steps of a command, each as an argument vector."""
    steps: list[list[str]] = [[]]
    for token in shlex.split(text):
        if token == "&&":
            steps.append([])
        else:
            steps[-1].append(token)
    return steps
