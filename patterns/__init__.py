"""Data package: the task patterns that ship with iterplan (one YAML file each)."""
