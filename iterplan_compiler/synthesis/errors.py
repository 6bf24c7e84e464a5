"""Errors raised by the synthesis engine."""


class SynthesisError(ValueError):
    """The problem is outside what the GR(1) engine (and MTSA's GR(1) path) accepts."""
