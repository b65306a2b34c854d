"""Dry run: fly the plan against fake vehicles over MAVLink and measure it (coverage, flown circles)."""
