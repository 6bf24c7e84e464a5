"""``iterplan synth`` and ``iterplan check`` (click commands the CLI group registers).

Exit codes: 0 realizable / controller passes, 1 unrealizable / controller fails,
2 bad input (a ``file:line:col: message`` line, never a traceback).
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import click

from iterplan_compiler.synthesis.errors import SynthesisError
from runtime.errors import InputError

from . import Command

YAML_SUFFIXES = (".yaml", ".yml")


class _Loaded:
    """A spec ready for synthesis: the front-end spec, its name and its source bytes."""

    def __init__(self, spec, name: str, path: Path, text: str, default_controller: str | None,
                 data: bytes | None = None):
        self.spec = spec
        self.data = data if data is not None else text.encode()
        self.name = name
        self.path = path
        self.text = text
        self.default_controller = default_controller

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.data).hexdigest()


def _fsp():
    try:
        from iterplan_compiler.fsp import FspError, load_spec, load_spec_file
    except ImportError as exc:  # the front end is a separate component
        raise InputError(f"the FSP front end is not available: {exc}") from exc
    return FspError, load_spec, load_spec_file


def _load(path_str: str) -> _Loaded:
    """Load an .lts spec, or compile a task YAML to its spec first."""
    FspError, load_spec, load_spec_file = _fsp()
    path = Path(path_str)
    if not path.exists():  # a FIFO or a folder: the reader below says what it is
        raise InputError(f"{path}: no such file")
    if path.suffix.lower() in YAML_SUFFIXES:
        try:
            from iterplan_compiler.compile import compile_task_file
        except ImportError as exc:
            raise InputError(f"{path}: task compilation is not available: {exc}") from exc
        from iterplan_compiler.errors import TaskError

        try:
            task = compile_task_file(path)
        except (TaskError, FspError, ValueError, OSError) as exc:
            raise InputError(str(exc)) from exc
        for warning in getattr(task, "warnings", None) or []:
            click.echo(f"warning: {warning}", err=True)
        text = task.spec_text
        try:
            spec = _load_text(load_spec, text, f"{path.stem}.lts")
        except FspError as exc:
            raise InputError(f"compiled spec of {path}: {exc}") from exc
        return _Loaded(spec, task.name, path, text, getattr(task, "controller_name", None))
    from runtime.safe_files import MIB, read_bytes

    try:
        data = read_bytes(path, 64 * MIB, "spec")  # a regular file of bounded size: never a hang
        text = data.decode()
        spec = _load_text(load_spec, text, str(path))
    except FspError as exc:
        raise InputError(str(exc)) from exc
    except UnicodeDecodeError:
        raise InputError(f"{path}: the spec is not UTF-8 text") from None
    return _Loaded(spec, path.stem, path, text, None, data)


def _load_text(load_spec, text: str, filename: str):
    try:
        return load_spec(text, filename=filename)
    except TypeError:
        return load_spec(text)


def _pick(loaded: _Loaded, requested: str | None,
          kinds=("controller", "heuristic", "monolithicDirector")) -> str:
    """The composite to synthesise: the requested one, else the only updatingController,
    else the only controller."""
    composites = loaded.spec.composites
    if requested:
        if requested not in composites:
            raise InputError(f"{loaded.path}: no composite {requested!r} (composites: "
                           f"{', '.join(composites) or 'none'})")
        return requested
    if loaded.default_controller and loaded.default_controller in composites:
        return loaded.default_controller
    updates = [n for n, c in composites.items() if c.kind == "updatingController"]
    if len(updates) == 1:
        return updates[0]   # the update is what such a file is for; it uses the others
    names = [n for n, c in composites.items() if c.kind in kinds]
    if len(names) == 1:
        return names[0]
    if not names:
        raise InputError(f"{loaded.path}: no controller composite (`controller ||C = (E)~{{S}}.`)")
    raise InputError(f"{loaded.path}: several controller composites ({', '.join(names)}); "
                   "choose one with --controller NAME")


def _problem(loaded: _Loaded, name: str):
    FspError, _, _ = _fsp()
    try:
        return loaded.spec.synthesis_problem(name)
    except (FspError, SynthesisError) as exc:
        raise InputError(str(exc)) from exc


def _ms(seconds) -> str:
    return "?" if seconds is None else f"{seconds * 1000:.1f} ms"


@click.command("synth", cls=Command)
@click.argument("spec", metavar="SPEC.lts|TASK.yaml")
@click.option("--controller", "controller_name", metavar="NAME", help="Composite to synthesise.")
@click.option("--backend", type=click.Choice(["builtin", "mtsa"]), default="builtin", show_default=True)
@click.option("--mtsa-jar", type=click.Path(dir_okay=False), help="MTSA jar for --backend mtsa.")
@click.option("--minimise", is_flag=True, help="Write the minimal controller (same traces).")
@click.option("-o", "--output", "out_dir", type=click.Path(file_okay=False), default=".",
              show_default=True, help="Directory for NAME.controller.{json,lts,dot}.")
@click.option("--max-states", type=click.IntRange(min=1), default=None, metavar="N",
              help="State budget of every composition and of the game (default 3000000, or "
                   "ITERPLAN_MAX_STATES): past it, exit 2 with the size reached.")
def synth(spec, controller_name, backend, mtsa_jar, minimise, out_dir, max_states=None):
    """Synthesise a controller for SPEC (exit 0 realizable, 1 unrealizable, 2 bad input)."""
    from iterplan_compiler.budget import max_states as state_budget

    with state_budget(max_states):
        _synth(spec, controller_name, backend, mtsa_jar, minimise, out_dir)


def _synth(spec, controller_name, backend, mtsa_jar, minimise, out_dir) -> None:
    from iterplan_compiler.synthesis.api import solve_composite
    from iterplan_compiler.synthesis.minimise import minimise as minimise_lts
    from iterplan_compiler.synthesis.output import replaced_from_another_spec, write_controller_files

    if backend == "mtsa" and Path(spec).suffix.lower() not in YAML_SUFFIXES:
        loaded = _load_for_mtsa(spec)   # MTSA reads the file as it is
    else:
        loaded = _load(spec)
    name = _pick_for_mtsa(loaded, controller_name, mtsa_jar) if loaded.spec is None else \
        _pick(loaded, controller_name)
    kind = loaded.spec.composites[name].kind if loaded.spec is not None else "mtsa"
    out_name = name if loaded.path.suffix.lower() not in YAML_SUFFIXES else loaded.name
    if backend == "mtsa":
        result = _run_mtsa(loaded, name, mtsa_jar, out_dir)
    else:
        FspError, _, _ = _fsp()
        try:
            result = solve_composite(loaded.spec, name)
        except (FspError, SynthesisError) as exc:
            raise InputError(str(exc)) from exc
    controller = result.controller
    if controller is not None and minimise:
        controller = minimise_lts(controller, name)
    stale = replaced_from_another_spec(out_dir, out_name, loaded.sha256)
    if stale is not None:
        click.echo(f"warning: replacing {stale}, which was synthesised from another spec "
                   "(give each spec its own -o DIR to keep both)", err=True)
    written = write_controller_files(result, out_dir, out_name, loaded.sha256, backend, controller)

    stats = result.stats or {}
    click.echo(f"{name}: {result.verdict}  [{kind}, {backend}]")
    if result.verdict == "process":
        click.echo(f"  time: {_ms(stats.get('seconds'))}")
    else:
        click.echo(f"  plant states: {stats.get('plant_states')}, game states: {stats.get('game_states')}, "
                   f"time: {_ms(stats.get('seconds'))}")
    for w in getattr(result, "warnings", None) or []:
        click.echo(f"  warning: {w}")
    if controller is not None:
        what = "states" if result.verdict == "process" else "controller states"
        click.echo(f"  {what}: {controller.n_states}" + (" (minimised)" if minimise else ""))
    if result.verdict in ("unrealizable", "incompatible"):
        if getattr(result, "failing_goal", None):
            click.echo(f"  cannot guarantee: {result.failing_goal}")
        play = getattr(result, "counterplay", None)
        if play is not None:
            click.echo(f"  environment wins with: {play.format()}")
            if any(step.player == "ctrl" for step in [*play.prefix, *play.cycle]):
                click.echo("    (labels in [brackets] are controller moves; every alternative also loses)")
            if play.note:
                click.echo(f"    ({play.note})")
    click.echo("  wrote: " + ", ".join(str(p) for p in written))
    sys.exit(0 if result.verdict in ("realizable", "process", "compatible") else 1)


def _load_for_mtsa(path_str: str) -> _Loaded:
    """An .lts file for MTSA, unparsed: the builtin front end must not refuse what MTSA reads.
    The builtin's reading is kept when it has one, to pick the controller by default."""
    path = Path(path_str)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        data = path.read_bytes()
        text = data.decode()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: {exc}") from exc
    FspError, load_spec, _ = _fsp()
    try:
        spec = _load_text(load_spec, text, str(path))
    except FspError:
        spec = None
    return _Loaded(spec, path.stem, path, text, None, data)


def _pick_for_mtsa(loaded: _Loaded, requested: str | None, jar) -> str:
    """The composite to hand to MTSA: the requested one, else the only one MTSA lists."""
    if requested:
        return requested
    try:
        from iterplan_compiler.synthesis.mtsa import list_composites

        names = list_composites(str(loaded.path), jar=jar)
    except Exception as exc:  # MtsaBackendError carries a user-facing message
        raise InputError(str(exc)) from exc
    if len(names) == 1:
        return names[0]
    raise InputError(f"{loaded.path}: choose the composite with --controller NAME "
                   f"(MTSA lists: {', '.join(names) or 'none'})")


def _run_mtsa(loaded: _Loaded, name: str, jar, out_dir):
    try:
        from iterplan_compiler.synthesis.mtsa import synthesise_with_mtsa
    except ImportError as exc:
        raise InputError(f"the MTSA backend is not available: {exc}") from exc
    spec_path = loaded.path
    if spec_path.suffix.lower() in YAML_SUFFIXES:
        # MTSA needs a file: keep the compiled spec next to the controller files.
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        spec_path = Path(out_dir) / f"{loaded.name}.lts"
        spec_path.write_text(loaded.text)
    try:
        return synthesise_with_mtsa(str(spec_path), name, jar=jar)
    except Exception as exc:  # MtsaBackendError and friends carry a user-facing message
        raise InputError(str(exc)) from exc


@click.command("check", cls=Command)
@click.argument("spec", metavar="SPEC.lts")
@click.option("--controller", "controller_name", metavar="NAME", help="Controller composite of SPEC.")
@click.option("--with", "controller_json", required=True, metavar="CONTROLLER.json",
              help="Controller file written by `iterplan synth`.")
def check(spec, controller_name, controller_json):
    """Verify CONTROLLER.json against SPEC (exit 0 passes, 1 fails, 2 bad input)."""
    from iterplan_compiler.synthesis.check import check_controller
    from iterplan_compiler.synthesis.output import ControllerFileError, read_controller

    loaded = _load(spec)
    name = _pick(loaded, controller_name)
    problem = _problem(loaded, name)
    try:
        lts, controllable, doc = read_controller(controller_json)
    except ControllerFileError as exc:
        raise InputError(str(exc)) from exc
    if doc.get("spec_sha256") not in (None, loaded.sha256):
        click.echo(f"warning: {controller_json} was synthesised from a different spec", err=True)
    extra = sorted(controllable - problem.controllable)
    if extra:
        click.echo(f"warning: the controller file calls {', '.join(extra)} controllable; "
                   "the spec does not", err=True)
    report = check_controller(problem, lts)
    if report.ok:
        click.echo(f"{name}: {report.format()}")
        sys.exit(0)
    click.echo(f"{name}: controller FAILS")
    for line in report.format().splitlines():
        click.echo(f"  {line}")
    sys.exit(1)


commands = [synth, check]
