"""FSP front end: MTSA's FSP/FLTL dialect -> explicit LTSs and synthesis problems.

Public API: ``load_spec``, ``load_spec_file``, ``Spec``, ``Composite``, ``FspError``.
"""

from .errors import FspError
from .spec import Composite, ControllerSpec, Spec, load_spec, load_spec_file

__all__ = ["FspError", "Spec", "Composite", "ControllerSpec", "load_spec", "load_spec_file"]
