"""Data package: the ready tasks shipped with iterplan (one YAML file each)."""
