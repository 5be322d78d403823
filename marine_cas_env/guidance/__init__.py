"""Paths, formation offsets, gamma coordination and path-following guidance (docs/design.md §3)."""
