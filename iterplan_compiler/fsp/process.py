"""FSP process definitions -> explicit LTS (LTSA semantics).

Every local process instance (each index value in its declared range) is compiled,
so the alphabet holds every label the expanded body can perform, as in LTSA;
the result is then cut down to the part reachable from the initial state.
Guarded-out branches contribute nothing.
"""

from __future__ import annotations

from ..lts import ERROR, LTS
from . import lts_ops
from .syntax import Token, Tree
from .values import Scope


class ProcessBuilder:
    """Compiles one ``process_def`` tree under given parameter values."""

    def __init__(self, scope: Scope, tree: Tree, env: dict, name: str, sequential=None):
        self.scope = scope
        # sequential(name, args, where) -> (LTS, END state or None): another top-level
        # process, for the elements of ``P = A; B; Q`` (Elaboration supplies it).
        self.sequential = sequential
        self.extra_alphabet: set[str] = set()
        self.end_state: int | None = None
        self.tree = tree
        self.env = env
        self.name = name
        self.def_name = str(tree.children[0])
        self.trans: list[dict[str, list[int]]] = []
        self.keys: dict[tuple, int] = {}       # (local name, indices) / (node id, env) -> state
        self.pending: list[tuple[int, Tree, dict]] = []
        self.locals: dict[str, list[tuple[list[Tree], Tree]]] = {}
        self.resolving: set[tuple] = set()
        self.warnings: list[str] = []

    # ------------------------------------------------------------------ build
    def build(self) -> LTS:
        ch = self.tree.children
        pos = 1
        if pos < len(ch) and isinstance(ch[pos], Tree) and ch[pos].data == "params":
            pos += 1
        main_body = ch[pos]
        extras = ch[pos + 1:]
        local_defs = [c for c in extras if isinstance(c, Tree) and c.data == "local_def"]
        for d in local_defs:
            name = str(d.children[0])
            pats = [c for c in d.children[1:-1]]
            self.locals.setdefault(name, []).append((pats, d.children[-1]))
        initial = self.state_of(main_body, self.env)
        self.keys[(self.def_name, ())] = initial
        for d in local_defs:            # compile every instance, for the alphabet
            name = str(d.children[0])
            for key in self._instances(d):
                self.state_for(name, key, d)
        self._drain()
        alphabet = {a for row in self.trans for a in row} | self.extra_alphabet
        alphabet.discard("tau")
        if initial == ERROR:
            # LTSA (StateMachine.check_for_ERROR): a process whose initial state is
            # ERROR is the one-state machine 0 -tau-> ERROR, over its whole alphabet.
            self.trans = [{"tau": [ERROR]}]
            initial = 0
        lts = LTS(self.name, frozenset(alphabet), self.trans, initial)
        for c in extras:
            if not isinstance(c, Tree):
                continue
            if c.data == "alph_ext":
                ext = self.scope.set_labels(c.children[0], self.env)
                lts = LTS(lts.name, lts.alphabet | frozenset(ext), lts.trans, lts.initial)
            elif c.data == "relabel":
                lts = lts_ops.relabel(lts, relabel_pairs(self.scope, c, self.env))
            elif c.data in ("hide", "expose"):
                pats = self.scope.set_labels(c.children[0], self.env)
                lts = lts_ops.hide(lts, pats, expose=c.data == "expose")
        end = self.keys.get(("<dead>", "END"))
        if end is None:
            return lts_ops.reachable(lts)
        # Remember END through the renumbering (sequential composition glues on it).
        lts.trans[end][END_MARK] = [end]
        lts = lts_ops.reachable(lts)
        for s, row in enumerate(lts.trans):
            if row.pop(END_MARK, None) is not None:
                self.end_state = s
        return lts

    def _instances(self, d: Tree):
        envs = [((), dict(self.env))]
        for pat in d.children[1:-1]:
            idx = pat.children[0]
            step = []
            for key, e in envs:
                if idx.data == "index_bind":
                    for v in self.scope.range_values(idx.children[1], e):
                        step.append((key + (v,), {**e, str(idx.children[0]): v}))
                else:
                    step.append((key + (self.scope.eval(idx.children[0], e),), e))
            envs = step
        return [k for k, _ in envs]

    def _drain(self):
        while self.pending:
            sid, choice, env = self.pending.pop()
            self._fill_choice(sid, choice, env)

    # ----------------------------------------------------------------- states
    def new_state(self) -> int:
        self.trans.append({})
        return len(self.trans) - 1

    def state_of(self, node, env: dict) -> int:
        """The state for a local-process term (creating it if needed)."""
        if isinstance(node, Token):
            if node.type == "ERROR":
                return ERROR
            return self._dead(node.type)
        kind = node.data
        if kind in ("choice", "foreach_choice"):
            key = (id(node), _env_key(env))
            sid = self.keys.get(key)
            if sid is None:
                sid = self.keys[key] = self.new_state()
                self.pending.append((sid, node, env))
            return sid
        if kind == "proc_ref":
            name = str(node.children[0])
            idx = tuple(self.scope.eval(i.children[0], env) for i in node.children[1:])
            return self.state_for(name, idx, node)
        if kind == "proc_call":
            raise self.scope.err(node, f"calling process {node.children[0]} with arguments inside "
                                       "a process body is not supported (only local processes "
                                       "can be referenced)")
        if kind == "seq_process":
            return self._sequence(node, env)
        if kind == "if_process":
            cond = self.scope.int_of(node.children[0], env)
            if cond:
                return self.state_of(node.children[1], env)
            if len(node.children) > 2:
                return self.state_of(node.children[2], env)
            return self._dead("STOP")
        if kind == "action_prefix":
            key = (id(node), _env_key(env))
            sid = self.keys.get(key)
            if sid is None:
                sid = self.keys[key] = self.new_state()
                self._add_prefix(sid, node, env)
            return sid
        raise self.scope.err(node, f"unsupported process term: {kind}")

    def _sequence(self, node: Tree, env: dict) -> int:
        """``A(x); B; Q``: copies of the top-level processes A, B, each one's END glued to
        the start of the next, the last element a local state (LTSA SeqProcessRef,
        CompactState.sequentialCompose). ``Q`` may name this process itself."""
        *parts, last = node.children
        machines = [self._sequence_part(part, env) for part in parts]
        ids = [{s: self.new_state() for s in range(len(m.trans)) if s != end}
               for m, end in machines]
        starts = [ids[k].get(m.initial) for k, (m, _) in enumerate(machines)]
        first = next((st for st in starts if st is not None), None)
        if first is not None and (self.def_name, ()) not in self.keys:
            self.keys[(self.def_name, ())] = first      # `P = A; B; P.` loops to the start
        after = self.state_of(last, env)
        for k in range(len(machines) - 1, -1, -1):
            machine, end = machines[k]
            mapping = {**ids[k], end: after, ERROR: ERROR}
            for s, row in enumerate(machine.trans):
                if s == end:
                    continue
                out = self.trans[mapping[s]]
                for a, targets in row.items():
                    out[a] = [mapping[t] for t in targets]
            self.extra_alphabet |= machine.alphabet
            after = mapping[machine.initial]
        return after

    def _sequence_part(self, part, env: dict):
        if not (isinstance(part, Tree) and part.data in ("proc_ref", "proc_call")) or \
                self.sequential is None:
            raise self.scope.err(part, "a sequential composition element must name a process")
        name = str(part.children[0])
        args = [self.scope.eval(c.children[0], env) for c in part.children[1:]
                if isinstance(c, Tree) and c.data == "index"]
        for c in part.children[1:]:
            if isinstance(c, Tree) and c.data == "args":
                args += [self.scope.eval(a, env) for a in c.children]
        machine, end = self.sequential(name, tuple(args), part)
        if end is None:
            raise self.scope.err(part, f"process is not sequential - {name} (it never "
                                       "reaches END)")
        return machine, end

    def _dead(self, kind: str) -> int:
        key = ("<dead>", kind)
        if key not in self.keys:
            self.keys[key] = self.new_state()
        return self.keys[key]

    def state_for(self, name: str, idx: tuple, where) -> int:
        """State of local process ``name[idx]`` (the main process has no indices)."""
        key = (name, idx)
        if key in self.keys:
            return self.keys[key]
        if key in self.resolving:
            raise self.scope.err(where, f"process {name} is defined as itself (no action)")
        for pats, body in self.locals.get(name, []):
            env = self._match(pats, idx)
            if env is not None:
                self.resolving.add(key)
                sid = self.state_of(body, env)
                self.resolving.discard(key)
                self.keys[key] = sid
                return sid
        shown = name + "".join(f"[{v}]" for v in idx)
        line = getattr(getattr(where, "meta", None), "line", None) or getattr(where, "line", "?")
        if any(len(pats) == len(idx) for pats, _ in self.locals.get(name, [])):
            # LTSA: a reference whose index is out of the declared range is ERROR.
            self.warnings.append(f"line {line}: {shown} is outside the declared index range "
                                 f"of {name}: it is ERROR (as in LTSA)")
        else:
            # LTSA (StateExpr.endTransition / StateDefn.crunchAlias): a name that is not a
            # local definition of this process -- even a top-level process -- is ERROR.
            shown_dots = ".".join([name] + [str(v) for v in idx])
            self.warnings.append(f"line {line}: Warning - {shown_dots} defined to be ERROR "
                                 f"({shown} is not a local process of {self.def_name}; "
                                 "MTSA does not call other top-level processes from a body)")
        self.keys[key] = ERROR
        return ERROR

    def _match(self, pats, idx) -> dict | None:
        if len(pats) != len(idx):
            return None
        env = dict(self.env)
        for pat, v in zip(pats, idx):
            p = pat.children[0]
            if p.data == "index_bind":
                if v not in self.scope.range_values(p.children[1], env):
                    return None
                env[str(p.children[0])] = v
            elif self.scope.eval(p.children[0], env) != v:
                return None
        return env

    # ------------------------------------------------------------ transitions
    def _fill_choice(self, sid: int, choice: Tree, env: dict):
        if choice.data == "foreach_choice":
            # LTSA StateExpr.addTransitions: every choice once per value of the label element.
            labels_node, body = choice.children
            for _label, env2 in self.scope.labels_binding(labels_node, env):
                self._fill_choice(sid, body, env2)
            return
        for elem in choice.children:
            if elem.data == "guarded_choice":
                if self.scope.int_of(elem.children[0].children[0], env):
                    self._fill_choice(sid, elem.children[1], env)
                continue
            parts = elem.children
            if parts[0].data == "guard":
                if not self.scope.int_of(parts[0].children[0], env):
                    continue
                parts = parts[1:]
            self._add_prefix(sid, parts[0], env)

    def _add_prefix(self, sid: int, prefix: Tree, env: dict):
        labels_node, _arrow, rest = prefix.children
        row = self.trans[sid]
        for label, env2 in self.scope.labels_binding(labels_node, env):
            target = self.state_of(rest, env2)
            row = self.trans[sid]
            lst = row.setdefault(label, [])
            if target not in lst:
                lst.append(target)


END_MARK = "\0END"   # a transient self-loop that marks the END state through renumbering


def _env_key(env: dict) -> tuple:
    return tuple(sorted(env.items(), key=lambda kv: kv[0]))


def relabel_pairs(scope: Scope, node: Tree, env: dict) -> list[tuple[str, str]]:
    """Expand a ``/{new/old, ...}`` tree into (new, old) label pairs."""
    pairs = []
    for item in node.children:
        if item.data == "relabel_forall":
            decls = [c for c in item.children if c.data == "index_decl"]
            items = [c for c in item.children if c.data != "index_decl"]
            for e in scope.bindings(decls, env):
                pairs += relabel_pairs(scope, Tree("relabel", items), e)
            continue
        new_node, old_node = item.children
        for new, e2 in scope.labels_binding(new_node, env):
            for old in scope.labels(old_node, e2):
                pairs.append((new, old))
    return pairs
