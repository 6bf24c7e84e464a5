"""Data package: the Jinja building blocks that patterns compose into MTSA specs."""
