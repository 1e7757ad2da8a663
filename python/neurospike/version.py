"""The version of neurospike (also in pyproject.toml; tests/python/test_import.py checks they agree)."""

__version__ = "0.1.0"
