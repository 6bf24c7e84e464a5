"""Text -> FSP syntax tree (``syntax.py``, built from lark's), with MTSA-like error messages.

lark is imported only when a text is really parsed: a tree from the disk cache needs none of it.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import sys
from functools import lru_cache
from pathlib import Path

from ..cache import user_cache_folder
from .errors import FspError
from .syntax import Tree, from_lark

GRAMMAR = Path(__file__).with_name("fsp.lark")

# Readable names for the grammar's terminals in "expected ..." messages.
_TOKEN_NAMES = {
    "UPPER": "a name (upper case)", "LOWER": "an action label (lower case)", "INT": "a number",
    "RPAR": "')'", "LPAR": "'('", "RBRACE": "'}'", "LBRACE": "'{'", "RSQB": "']'", "LSQB": "'['",
    "COMMA": "','", "DOT": "'.'", "EQUAL": "'='", "COLON": "':'", "ARROW": "'->'", "IFF": "'<->'",
    "LTL_UW": "'U' or 'W'", "LTL_X": "'X'", "VBAR": "'|'", "SEMICOLON": "';'", "MORETHAN": "'>'",
    "LESSTHAN": "'<'", "PLUS": "'+'", "SLASH": "'/'", "BACKSLASH": "'\\'", "TILDE": "'~'",
    "CMP_OP": "a comparison", "ADD_OP": "'+' or '-'", "MUL_OP": "'*', '/' or '%'",
    "PREFIX_KW": "a prefix keyword", "AT": "'@'", "QUOTED": "a quoted label", "$END": "end of file",
    "STOP": "STOP", "END": "END", "ERROR": "ERROR",
}
_LTL_BINARY = {"ARROW", "IFF", "LTL_UW"}


@lru_cache(maxsize=1)
def _parser():
    # Building the LALR tables takes about 0.2 s, most of a short command's time:
    # lark keeps them in a cache file, which it checks against a hash of the
    # grammar, the options and the lark and Python versions, and rebuilds when
    # any differs (or when the file cannot be read or written).
    import lark

    grammar = GRAMMAR.read_text()
    return lark.Lark(grammar, parser="lalr", propagate_positions=True, maybe_placeholders=False,
                     cache=_cache_file(grammar))


@lru_cache(maxsize=1)
def _grammar_key() -> str:
    """What a cached table or tree depends on: the grammar, lark's version and Python's.

    lark's version is read from its ``__init__.py`` without importing it (its whole text is
    hashed, so any other install of lark has another key too)."""
    spec = importlib.util.find_spec("lark")
    lark_init = Path(spec.origin).read_bytes() if spec is not None and spec.origin else b"no lark"
    text = f"{GRAMMAR.read_text()}{sys.version_info[:2]}"
    return hashlib.sha256(text.encode() + lark_init).hexdigest()[:16]


def _cache_file(grammar: str) -> str | bool:
    """``.../iterplan/fsp-parser-HASH.lark``, or lark's own temporary file."""
    folder = user_cache_folder()
    if folder is None:
        return True
    # one file per grammar and version, so that two installs never overwrite each other's
    return os.path.join(folder, f"fsp-parser-{_grammar_key()}.lark")


def parse(text: str, filename: str = "<spec>") -> Tree:
    """Parse a whole spec; every syntax error becomes an FspError. Labels may contain
    ``?`` (MTS maybe transitions, see ``mts.py``; ``find_maybe_label`` locates one).

    A spec read before is not parsed again: its tree comes from a cache keyed by the
    SHA-256 of the text and of the grammar (``trees.py``). Lexing and parsing are most
    of a short ``iterplan synth``; a task compiled again renders the same text.
    """
    from . import trees

    key = trees.key(text, _grammar_key())
    tree = trees.load(key)
    if tree is not None:
        return tree
    from lark.exceptions import UnexpectedInput

    try:
        tree = from_lark(_parser().parse(text))
    except UnexpectedInput as exc:
        raise _translate(exc, text, filename) from None
    trees.store(key, tree)
    return tree


def find_maybe_label(text: str) -> tuple[int, int, str] | None:
    """(line, column, label) of the first label containing ``?`` outside comments:
    MTSA lexes ``?`` as part of an identifier and reads the label as an MTS maybe
    transition."""
    stripped = re.sub(r"/\*.*?\*/", lambda m: re.sub(r"[^\n]", " ", m.group()), text, flags=re.DOTALL)
    stripped = re.sub(r"//[^\n]*", "", stripped)
    for lineno, line in enumerate(stripped.split("\n"), 1):
        m = re.search(r"[A-Za-z0-9_]\?|\?[A-Za-z_]", line)
        if m:
            word = re.search(r"[A-Za-z0-9_?.]*\?[A-Za-z0-9_?]*", line[max(0, m.start() - 40):])
            return lineno, m.start() + 2, word.group() if word else "?"
    return None


def maybe_label_error(found: tuple[int, int, str], filename: str, where: str) -> FspError:
    """The refusal for a maybe label used where iterplan does not read MTSs."""
    line, column, label = found
    return FspError(
        f"'?' in the label '{label}': MTSA reads any label containing '?' as an MTS maybe "
        f"transition; iterplan solves MTS plants only in a controller composite (the MTS "
        f"control problem), not in {where}. Spell the action without '?', e.g. has.next or "
        "hasNext, if no maybe transition is meant", line, column, filename)


def _describe(expected) -> str:
    patterns = {t.name: t.pattern for t in _parser().terminals}
    names = set()
    for t in expected:
        if t in _TOKEN_NAMES:
            names.add(_TOKEN_NAMES[t])
        elif t in patterns and patterns[t].type == "str":
            names.add(repr(patterns[t].value))
        elif not t.startswith("__"):
            names.add(t)
    names = sorted(names)
    return ", ".join(names) if names else "something else"


def _translate(exc, text: str, filename: str) -> FspError:
    from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedToken

    line, col = getattr(exc, "line", None), getattr(exc, "column", None)
    if isinstance(exc, UnexpectedCharacters):
        char = text[exc.pos_in_stream] if exc.pos_in_stream < len(text) else "?"
        return FspError(f"unexpected character {char!r}", line, col, filename)
    if isinstance(exc, UnexpectedEOF):
        return FspError(f"unexpected end of file, expected {_describe(exc.expected)}",
                        line if line and line > 0 else None, None, filename)
    assert isinstance(exc, UnexpectedToken)
    tok = exc.token
    expected = set(exc.expected)
    if tok.type == "$END":
        return FspError(f"unexpected end of file, expected {_describe(expected)}",
                        None, None, filename)
    shown = repr(str(tok))
    if tok.type in _LTL_BINARY and "RPAR" in expected and "VBAR" not in expected:
        return FspError(
            f") expected to end LTL expression (at {shown}): MTSA allows at most one of "
            "-> <-> U W per parenthesis level, so parenthesise, e.g. [](p -> (!a W q))",
            line, col, filename)
    is_binary = tok.type in _LTL_BINARY or str(tok) in ("&&", "||", "->", "<->", "U", "W")
    if is_binary and "RPAR" not in expected and _looks_like_formula_top(text, tok):
        return FspError(
            f"unexpected {shown}: the top of an FLTL formula is a unary term, so a binary "
            "formula must be parenthesised, e.g. assert A = (F1 && F2) "
            "(MTSA: process identifier expected)", line, col, filename)
    if tok.type == "COMMA" and expected <= {"LOWER", "RBRACE"}:
        return FspError("unexpected ',': controllerSpec entries are separated by whitespace, "
                        "not commas (MTSA: Controller symbol expected)", line, col, filename)
    return FspError(f"unexpected {shown}, expected {_describe(expected)}", line, col, filename)


def _looks_like_formula_top(text: str, tok) -> bool:
    # Is the offending token on a definition that starts with an FLTL keyword?
    start = text.rfind("\n", 0, tok.start_pos)
    head = text[:tok.start_pos]
    last = max(head.rfind(k) for k in ("assert", "ltl_property", "constraint"))
    others = max(head.rfind(k) for k in ("fluent", "controllerSpec", "||", "set ", "const "))
    return last > others or (start >= 0 and last > start)
