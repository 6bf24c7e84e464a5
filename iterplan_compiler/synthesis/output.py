"""Controller files: ``NAME.controller.json`` / ``.lts`` / ``.dot``, and the JSON reader.

JSON format ``iterplan-controller/1``::

    {"format": "iterplan-controller/1", "verdict": ..., "spec_sha256": ..., "backend": ...,
     "controller": {"initial": 0, "states": N, "alphabet": [sorted], "controllable": [sorted],
                    "transitions": [[src, label, dst], ...]},
     "stats": {"plant_states": ..., "game_states": ..., "seconds": ...}}

``controller`` is null for an unrealizable verdict.  States are renumbered
breadth-first from the initial state (labels sorted), so the files are canonical.
The ``.lts`` file is an FSP process that MTSA loads; the ``.dot`` file draws
controllable edges solid and uncontrollable ones dashed (the paper's Fig. 2).
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

from runtime.controller import CONTROLLER_FORMAT as FORMAT
from runtime.controller import ControllerFileError, read_controller_file

from ..lts import ERROR, LTS
from .arraylts import ArrayLTS
from .minimise import reachable

__all__ = ["FORMAT", "ControllerFileError", "read_controller", "result_document", "dump_document",
           "write_controller_files", "controller_dict", "to_fsp", "to_dot"]


def sha256_of(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def controller_dict(lts: LTS, controllable, canonical: bool = False) -> dict:
    """The ``controller`` object of the JSON format (canonical numbering).

    ``canonical``: ``lts`` is already ``reachable``'s output (renumbering it again is the identity)."""
    lts = lts if canonical else reachable(lts)
    return {**_controller_head(lts, controllable), "transitions": [
        [s, a, t] for _, _, sources, labels, targets in _rows(lts) for s, a, t in zip(sources, labels, targets)]}


def _controller_head(lts: LTS, controllable) -> dict:
    alphabet = sorted(lts.alphabet)
    return {"initial": 0, "states": lts.n_states, "alphabet": alphabet,
            "controllable": sorted(a for a in alphabet if a in controllable)}


def _rows(lts: LTS, chunk: int = 4096):
    """Yield ``(lo, ptr, sources, labels, targets)`` per chunk of states from ``lo``:
    state ``lo + i``'s transitions are ``[ptr[i]:ptr[i + 1]]`` of the three lists,
    sorted by label (the files' order). Straight from the arrays of an ``ArrayLTS``."""
    if isinstance(lts, ArrayLTS) and lts.has_arrays():
        yield from lts.rows(chunk)
        return
    trans = lts.trans
    for lo in range(0, len(trans), chunk):
        ptr, sources, labels, targets = [0], [], [], []
        for s, out in enumerate(trans[lo:lo + chunk], lo):
            for a in sorted(out):
                for t in out[a]:
                    sources.append(s)
                    labels.append(a)
                    targets.append(t)
            ptr.append(len(labels))
        yield lo, ptr, sources, labels, targets


def result_document(result, spec_sha256: str, backend: str | None = None, canonical: bool = False) -> dict:
    """The whole JSON document for a SynthesisResult (``canonical`` as in ``controller_dict``)."""
    return _document(result, spec_sha256, backend, None if result.controller is None else
                     controller_dict(result.controller, result.controllable, canonical))


def _document(result, spec_sha256: str, backend: str | None, controller: dict | None) -> dict:
    stats = result.stats or {}
    return {
        "format": FORMAT,
        "verdict": result.verdict,
        "spec_sha256": spec_sha256,
        "backend": backend or getattr(result, "backend", "builtin"),
        "controller": controller,
        "stats": {k: stats.get(k) for k in ("plant_states", "game_states", "seconds")},
    }


def dump_document(doc: dict) -> str:
    """JSON text of a controller document, one transition per line."""
    controller = doc.get("controller")
    if not controller:
        return json.dumps(doc, indent=1) + "\n"
    head = {k: v for k, v in controller.items() if k != "transitions"}
    triples = controller["transitions"]
    rows = [(0, [0, len(triples)], *(list(x) for x in zip(*triples)))] if triples else []
    return "".join(_json_chunks(doc, head, rows))


def _json_chunks(doc: dict, head: dict, rows):
    """The JSON text of ``doc`` whose controller is ``head`` plus the transitions of
    ``rows`` (``_rows``'s chunks)."""
    inner = json.dumps(head, indent=1)[:-2].replace("\n", "\n ")
    text = json.dumps({**doc, "controller": "@@C@@"}, indent=1)
    before, after = text.split('"@@C@@"', 1)
    yield before + inner + ',\n  "transitions": [\n'
    quoted: dict[str, str] = {}  # json.dumps of each label once; the lines are json.dumps([s, a, t])
    sep = ""
    for _, _, sources, labels, targets in rows:
        for a in set(labels) - quoted.keys():
            quoted[a] = json.dumps(a)
        lines = [f"   [{s}, {quoted[a]}, {t}]" for s, a, t in zip(sources, labels, targets)]
        if lines:
            yield sep + ",\n".join(lines)
            sep = ",\n"
    yield "\n  ]\n }" + after + "\n"


def read_controller(path: str | Path) -> tuple[LTS, frozenset[str], dict]:
    """Read a controller JSON file: (LTS, controllable labels, whole document).

    The checks are the runtime's (``runtime.controller.read_controller_file``);
    here a transition may also lead to ERROR and the LTS may be nondeterministic,
    since ``iterplan check`` is there to find out.
    """
    doc, table = read_controller_file(path, deterministic=False, error_state=ERROR)
    trans: list[dict[str, list[int]]] = [{} for _ in range(table.states)]
    for src, label, dst in table.transitions:
        trans[src].setdefault(label, []).append(dst)
    lts = LTS(name=Path(path).name.split(".")[0], alphabet=frozenset(table.alphabet), trans=trans,
              initial=table.initial)
    return lts, table.controllable, doc


def process_name(name: str) -> str:
    """An FSP process identifier (upper-case first letter) derived from ``name``."""
    ident = re.sub(r"[^A-Za-z0-9_]", "_", name) or "C"
    if not ident[0].isupper():
        ident = "C_" + ident if not ident[0].isalpha() else ident[0].upper() + ident[1:]
    return ident


def fsp_label(label: str) -> str:
    """FSP spelling of a label: numeric segments become indices (``go.1`` -> ``go[1]``)."""
    parts = label.split(".")
    out = parts[0]
    for part in parts[1:]:
        out += f"[{part}]" if part[:1].isdigit() or part[:1] == "-" else f".{part}"
    return out


def to_fsp(lts: LTS, name: str, canonical: bool = False) -> str:
    """An MTSA-loadable FSP process with the controller's traces and alphabet."""
    return "".join(_fsp_chunks(lts if canonical else reachable(lts), name))


def _fsp_chunks(lts: LTS, name: str):
    """``to_fsp``'s text of a canonical ``lts``, a chunk of states at a time."""
    yield f"{process_name(name)} = Q0"
    spelt: dict[str, str] = {}
    bar = "\n\t  | "
    arrays = isinstance(lts, ArrayLTS) and lts.has_arrays()
    used: set[str] = set() if arrays else {a for out in lts.trans for a in out}
    for lo, ptr, _, labels, targets in _rows(lts):
        for a in set(labels) - spelt.keys():
            spelt[a] = fsp_label(a)
        if arrays:
            used.update(labels)
        choices = [f"{spelt[a]} -> {'ERROR' if t == ERROR else f'Q{t}'}" for a, t in zip(labels, targets)]
        yield "".join([f",\nQ{s}\t= ({bar.join(choices[p:q])})" if p < q else f",\nQ{s}\t= STOP"
                       for s, p, q in zip(range(lo, lo + len(ptr) - 1), ptr, ptr[1:])])
    if set(lts.alphabet) - used:
        yield "\n\t+{" + ", ".join(fsp_label(a) for a in sorted(lts.alphabet)) + "}"
    yield ".\n"


def to_dot(lts: LTS, name: str, controllable, canonical: bool = False) -> str:
    """Graphviz drawing: controllable edges solid, uncontrollable edges dashed."""
    return "".join(_dot_chunks(lts if canonical else reachable(lts), name, controllable))


def _dot_chunks(lts: LTS, name: str, controllable):
    """``to_dot``'s text of a canonical ``lts``, a chunk of states at a time."""
    yield f'digraph "{name}" {{\n  rankdir=LR;\n  node [shape=circle];\n  0 [style=bold];\n'
    edge: dict[str, str] = {}   # per label: the line's text after the target
    for _, _, sources, labels, targets in _rows(lts):
        for a in set(labels) - edge.keys():
            edge[a] = f' [label="{a}", style={"solid" if a in controllable else "dashed"}];\n'
        yield "".join([f"  {s} -> {'ERROR' if t == ERROR else t}{edge[a]}"
                       for s, a, t in zip(sources, labels, targets)])
    yield "}\n"


def _canonical(lts: LTS) -> LTS:
    """``reachable(lts)``, or ``lts`` itself when that renumbering is the identity (the
    engine's controllers are numbered so already): no copy of a big controller."""
    if isinstance(lts, ArrayLTS) and lts.has_arrays():
        return lts if lts.is_canonical() else reachable(lts)
    if lts.initial != 0:
        return reachable(lts)
    seen = bytearray(lts.n_states)
    seen[0] = 1
    at = 0
    count = 1
    while at < count:
        out = lts.trans[at]
        for label in sorted(out):
            for t in out[label]:
                if t != ERROR and not seen[t]:
                    if t != count:
                        return reachable(lts)
                    seen[t] = 1
                    count += 1
        at += 1
    return lts if count == lts.n_states else reachable(lts)


def write_controller_files(result, out_dir: str | Path, name: str, spec_sha256: str,
                           backend: str | None = None, controller: LTS | None = None) -> list[Path]:
    """Write NAME.controller.json (always) and .lts/.dot (when there is a controller).

    Each file is written whole or not at all (a temporary file renamed), streamed a
    chunk of states at a time, never held whole in memory; a folder that cannot be
    written is an ``InputError`` naming the path."""
    from runtime.atomic import ensure_dir, write_chunks_atomic

    out_dir = ensure_dir(out_dir)
    controller = result.controller if controller is None else controller
    if controller is None:
        doc = _document(result, spec_sha256, backend, None)
        return [write_chunks_atomic(out_dir / f"{name}.controller.json", [json.dumps(doc, indent=1) + "\n"])]
    controller = _canonical(controller)  # once for the three files
    doc = _document(result, spec_sha256, backend, "@@C@@")
    head = _controller_head(controller, result.controllable)
    written = [write_chunks_atomic(out_dir / f"{name}.controller.json", _json_chunks(doc, head, _rows(controller)))]
    fsp = _fsp_chunks(controller, name)
    header = f"// controller {name} ({doc['backend']}), spec sha256 {spec_sha256}\n"
    written.append(write_chunks_atomic(out_dir / f"{name}.controller.lts", _prefixed(header, fsp)))
    written.append(write_chunks_atomic(out_dir / f"{name}.controller.dot",
                                       _dot_chunks(controller, name, result.controllable)))
    return written


def _prefixed(first: str, chunks):
    yield first
    yield from chunks


_HEAD_SHA = re.compile(r'^ "spec_sha256": "([0-9a-f]{64})",$', re.MULTILINE)
_WHOLE_READ = 1 << 20


def replaced_from_another_spec(out_dir: str | Path, name: str, spec_sha256: str) -> Path | None:
    """The NAME.controller.json in ``out_dir`` that a write would replace, if another spec made it.

    A big file (a controller of 10^5 states is tens of MB) is not parsed whole: the
    writer puts ``spec_sha256`` among the first lines, which are read alone."""
    path = Path(out_dir) / f"{name}.controller.json"
    try:
        if path.stat().st_size > _WHOLE_READ:
            with path.open(encoding="utf-8", errors="replace") as fh:
                found = _HEAD_SHA.search(fh.read(1 << 16))
            if found is not None:
                return path if found.group(1) != spec_sha256 else None
        made_from = json.loads(path.read_text(encoding="utf-8")).get("spec_sha256")
    except (OSError, ValueError, AttributeError):
        return None
    return path if made_from not in (None, spec_sha256) else None
