"""iterplan compiler: YAML tasks to MTSA FSP/FLTL specs, and controller synthesis."""

__version__ = "0.1.0"
