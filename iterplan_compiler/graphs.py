"""Small explicit-graph algorithms shared by the counter-play finder, the checker, the
safety-only test of LTL properties and the monolithic director."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Hashable, Iterable


def sccs(nodes: Iterable[Hashable], succ: Callable[[Hashable], Iterable[Hashable]]) -> list[list]:
    """Strongly connected components (iterative Tarjan) of the graph induced on ``nodes``.

    ``succ(v)`` may return nodes outside ``nodes``; they are ignored.
    """
    nodes = list(nodes)
    inside = set(nodes)
    index: dict = {}
    low: dict = {}
    on_stack: set = set()
    stack: list = []
    result: list[list] = []
    counter = 0
    for root in nodes:
        if root in index:
            continue
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        work = [(root, iter([w for w in succ(root) if w in inside]))]
        while work:
            v, it = work[-1]
            advanced = False
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter([x for x in succ(w) if x in inside])))
                    advanced = True
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            if advanced:
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                result.append(comp)
    return result


def is_nontrivial(comp: list, succ: Callable[[Hashable], Iterable[Hashable]]) -> bool:
    """True when the SCC contains a cycle (more than one node, or a self-loop)."""
    return len(comp) > 1 or comp[0] in set(succ(comp[0]))


def bfs_path(
    start: Hashable,
    targets: Callable[[Hashable], bool],
    edges: Callable[[Hashable], Iterable[tuple[str, Hashable]]],
    allowed: Callable[[Hashable], bool] = lambda v: True,
    min_length: int = 0,
) -> list[tuple[str, Hashable]] | None:
    """Shortest labelled path from ``start`` to a node satisfying ``targets``.

    Returns ``[(label, node), ...]`` (empty if ``start`` itself qualifies and
    ``min_length`` is 0), or None.  Only nodes with ``allowed(node)`` are entered.
    """
    if min_length == 0 and targets(start):
        return []
    parent: dict = {}
    queue = deque([start])
    seen = {start}
    while queue:
        v = queue.popleft()
        for label, w in edges(v):
            if not allowed(w):
                continue
            if targets(w):
                path = [(label, w)]
                node = v
                while node != start:
                    label_p, prev = parent[node]
                    path.append((label_p, node))
                    node = prev
                return path[::-1]
            if w not in seen:
                seen.add(w)
                parent[w] = (label, v)
                queue.append(w)
    return None
