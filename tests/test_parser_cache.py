"""The FSP parser's tables come from a cache file: same parses, and a bad file is rebuilt."""

from __future__ import annotations

import pytest

from iterplan_compiler.fsp import FspError, parser

SPEC = "P = (a -> b -> P).\n||C = (P).\n"


@pytest.fixture
def fresh(monkeypatch, tmp_path):
    """The parser built anew, with its cache under tmp_path (and no parse-tree cache, which would
    answer a spec seen before without building the parser at all)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setenv("ITERPLAN_NO_CACHE", "1")
    parser._parser.cache_clear()
    yield tmp_path / "iterplan"
    parser._parser.cache_clear()


def cache_files(folder):
    return sorted(folder.glob("fsp-parser-*.lark"))


def test_the_first_build_writes_the_cache_and_the_next_reads_it(fresh):
    built = parser.parse(SPEC)
    [path] = cache_files(fresh)
    written = path.read_bytes()
    parser._parser.cache_clear()
    assert parser.parse(SPEC) == built
    assert path.read_bytes() == written


def test_a_damaged_cache_file_is_rebuilt(fresh):
    built = parser.parse(SPEC)
    [path] = cache_files(fresh)
    half = path.read_bytes()[:path.stat().st_size // 2]
    path.write_bytes(half)  # as if a run was killed while writing it
    parser._parser.cache_clear()
    assert parser.parse(SPEC) == built
    rebuilt = path.read_bytes()
    assert len(rebuilt) > len(half)
    parser._parser.cache_clear()
    assert parser.parse(SPEC) == built
    assert path.read_bytes() == rebuilt  # read, not rebuilt again


def test_errors_are_located_with_a_cached_parser(fresh):
    parser.parse(SPEC)
    parser._parser.cache_clear()
    with pytest.raises(FspError) as err:
        parser.parse("P = (a -> ).\n", "x.lts")
    assert str(err.value).startswith("x.lts:1:")


def test_an_unwritable_cache_folder_still_parses(monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    parser._parser.cache_clear()
    try:
        assert parser.parse(SPEC).data
    finally:
        parser._parser.cache_clear()
