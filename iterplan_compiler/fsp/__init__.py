"""FSP front end: MTSA's FSP/FLTL dialect -> explicit LTSs and GR(1) synthesis problems.

Public API::

    load_spec(text, filename="<spec>") -> Spec
    load_spec_file(path) -> Spec
    Spec.composites                      # name -> Composite(.name .kind .prefixes .line .goal)
    Spec.synthesis_problem(name, resolve=None) -> lts.SynthesisProblem
    Spec.compose(name, resolve=None) -> LTS      # plain composites
    Spec.lts(name, resolve=None) -> LTS          # any process or composite name
    Spec.process(name, args=()) -> LTS
    Spec.monitor(name) -> LTS                    # ltl_property / constraint automaton
    Spec.environment_alphabet(name) / Spec.body_machines(name)
    Spec.controller_spec(name) / Spec.finish_controller(name, controller)
    Spec.fluents, Spec.warnings, Spec.controller_specs
    FspError(message, line, column, filename)    # str() = "file:line:col: message"

``resolve(name) -> LTS`` is called for every controller/heuristic/checkCompatibility
composite that another composite uses, so the synthesis layer supplies controllers.
Returned LTSs may be cached and shared: treat them as read-only.
"""

from .errors import FspError
from .spec import Composite, ControllerSpec, Spec, load_spec, load_spec_file

__all__ = ["Composite", "ControllerSpec", "FspError", "Spec", "load_spec", "load_spec_file"]
