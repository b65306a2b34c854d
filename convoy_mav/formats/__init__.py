"""File formats: one module per format, each `dumps(...) -> str` and `loads(str) -> ...`, exact round trips."""
