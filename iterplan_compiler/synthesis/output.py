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
from .minimise import reachable

__all__ = ["FORMAT", "ControllerFileError", "read_controller", "result_document", "dump_document",
           "write_controller_files", "controller_dict", "to_fsp", "to_dot"]


def sha256_of(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def controller_dict(lts: LTS, controllable, canonical: bool = False) -> dict:
    """The ``controller`` object of the JSON format (canonical numbering).

    ``canonical``: ``lts`` is already ``reachable``'s output (renumbering it again is the identity)."""
    lts = lts if canonical else reachable(lts)
    alphabet = sorted(lts.alphabet)
    return {
        "initial": 0,
        "states": lts.n_states,
        "alphabet": alphabet,
        "controllable": sorted(a for a in alphabet if a in controllable),
        "transitions": [[s, a, t] for s, out in enumerate(lts.trans) for a in sorted(out) for t in out[a]],
    }


def result_document(result, spec_sha256: str, backend: str | None = None, canonical: bool = False) -> dict:
    """The whole JSON document for a SynthesisResult (``canonical`` as in ``controller_dict``)."""
    stats = result.stats or {}
    return {
        "format": FORMAT,
        "verdict": result.verdict,
        "spec_sha256": spec_sha256,
        "backend": backend or getattr(result, "backend", "builtin"),
        "controller": None if result.controller is None else controller_dict(result.controller, result.controllable,
                                                                                     canonical),
        "stats": {k: stats.get(k) for k in ("plant_states", "game_states", "seconds")},
    }


def dump_document(doc: dict) -> str:
    """JSON text of a controller document, one transition per line."""
    controller = doc.get("controller")
    if not controller:
        return json.dumps(doc, indent=1) + "\n"
    head = {k: v for k, v in controller.items() if k != "transitions"}
    quoted: dict[str, str] = {}  # json.dumps of each label once; the lines are json.dumps([s, a, t])
    for _, a, _ in controller["transitions"]:
        if a not in quoted:
            quoted[a] = json.dumps(a)
    body = ",\n".join([f"   [{s}, {quoted[a]}, {t}]" for s, a, t in controller["transitions"]])
    inner = json.dumps(head, indent=1)[:-2].replace("\n", "\n ")
    inner += ',\n  "transitions": [\n' + body + "\n  ]\n }"
    text = json.dumps({**doc, "controller": "@@C@@"}, indent=1)
    return text.replace('"@@C@@"', inner) + "\n"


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
    lts = lts if canonical else reachable(lts)
    proc = process_name(name)
    lines = [f"{proc} = Q0"]
    for s, out in enumerate(lts.trans):
        choices = [f"{fsp_label(a)} -> {'ERROR' if t == ERROR else f'Q{t}'}" for a in sorted(out) for t in out[a]]
        body = "(" + "\n\t  | ".join(choices) + ")" if choices else "STOP"
        lines.append(f"Q{s}\t= {body}")
    used = {a for out in lts.trans for a in out}
    text = ",\n".join(lines)
    if set(lts.alphabet) - used:
        text += "\n\t+{" + ", ".join(fsp_label(a) for a in sorted(lts.alphabet)) + "}"
    return text + ".\n"


def to_dot(lts: LTS, name: str, controllable, canonical: bool = False) -> str:
    """Graphviz drawing: controllable edges solid, uncontrollable edges dashed."""
    lts = lts if canonical else reachable(lts)
    out = [f'digraph "{name}" {{', "  rankdir=LR;", "  node [shape=circle];", "  0 [style=bold];"]
    for s, trans in enumerate(lts.trans):
        for a in sorted(trans):
            for t in trans[a]:
                style = "solid" if a in controllable else "dashed"
                dst = "ERROR" if t == ERROR else str(t)
                out.append(f'  {s} -> {dst} [label="{a}", style={style}];')
    out.append("}")
    return "\n".join(out) + "\n"


def _canonical(lts: LTS) -> LTS:
    """``reachable(lts)``, or ``lts`` itself when that renumbering is the identity (the
    engine's controllers are numbered so already): no copy of a big controller."""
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

    Each file is written whole or not at all (a temporary file renamed); a folder
    that cannot be written is an ``InputError`` naming the path."""
    from dataclasses import replace

    from runtime.atomic import ensure_dir, write_text_atomic

    out_dir = ensure_dir(out_dir)
    controller = result.controller if controller is None else controller
    if controller is not None:
        result = replace(result, controller=_canonical(controller))  # once for the three files
    doc = result_document(result, spec_sha256, backend, canonical=True)
    written = [write_text_atomic(out_dir / f"{name}.controller.json", dump_document(doc))]
    if result.controller is not None:
        written.append(write_text_atomic(out_dir / f"{name}.controller.lts",
                                         f"// controller {name} ({doc['backend']}), spec sha256 {spec_sha256}\n"
                                         + to_fsp(result.controller, name, canonical=True)))
        written.append(write_text_atomic(out_dir / f"{name}.controller.dot",
                                         to_dot(result.controller, name, result.controllable, canonical=True)))
    return written


def replaced_from_another_spec(out_dir: str | Path, name: str, spec_sha256: str) -> Path | None:
    """The NAME.controller.json in ``out_dir`` that a write would replace, if another spec made it."""
    path = Path(out_dir) / f"{name}.controller.json"
    try:
        made_from = json.loads(path.read_text(encoding="utf-8")).get("spec_sha256")
    except (OSError, ValueError, AttributeError):
        return None
    return path if made_from not in (None, spec_sha256) else None
