"""Shared building blocks with no domain knowledge: errors, atomic file I/O, grid geometry."""
