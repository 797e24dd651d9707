"""The version of pp3rss (the one in pyproject.toml), for the files that record it."""
__version__ = "0.1.0"
