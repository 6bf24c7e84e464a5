"""FSP parse trees kept on disk (``iterplan_compiler.cache``), keyed by the SHA-256 of the spec's
text and of the grammar key (grammar, lark and Python versions): a hit is the tree the parser
would build. Trees are pickles, read with the trust one gives one's own cache folder (lark keeps
its parse tables the same way); an unreadable one is parsed again.
"""

from __future__ import annotations

import pickle

from ..cache import DiskCache, digest

_TREES = DiskCache("fsp-trees", limit=256)


def key(text: str, grammar_key: str) -> str:
    """The cache key of ``text`` under a grammar."""
    return digest(grammar_key, text)


def load(k: str):
    """The cached tree for ``k``, or None."""
    data = _TREES.get(k)
    if data is None:
        return None
    try:
        return pickle.loads(data)
    except Exception:   # a truncated or foreign file: parse again
        return None


def store(k: str, tree) -> None:
    """Keep ``tree`` under ``k``."""
    try:
        data = pickle.dumps(tree, protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PickleError, RecursionError, TypeError):
        return
    _TREES.put(k, data)
