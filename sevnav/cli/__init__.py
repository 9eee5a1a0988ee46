"""Command-line entry points: the composition root of the package (imports lazily)."""
