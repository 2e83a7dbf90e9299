"""test/conftest.py's queue: the files it names as the longest exist (a renamed one would leave the
balance to xdist's default again, silently), and the collection puts them first, in its order.
That xdist's controller keeps that order (``loadscopereorder`` off under ``--dist loadfile``) is
not seen from here: a worker's own options say neither (measured: ``dist`` "no" in a worker)."""

from __future__ import annotations

from pathlib import Path

from conftest import LONGEST_FIRST

HERE = Path(__file__).resolve().parent


def test_the_longest_files_exist():
    missing = [name for name in LONGEST_FIRST if not (HERE / name).is_file()]
    assert missing == []


def test_the_collection_puts_the_longest_files_first(request):
    files = list(dict.fromkeys(item.path.name for item in request.session.items))
    named = [name for name in files if name in LONGEST_FIRST]
    # those of the run (all, in the suite's), first and in the list's order
    assert files[:len(named)] == named == [name for name in LONGEST_FIRST if name in named]
