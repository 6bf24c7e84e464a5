"""iterplan runtime: plan interpreter and hybrid control layer (iterator, sorter, motion planner)."""
