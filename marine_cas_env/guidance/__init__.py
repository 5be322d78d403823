"""Paths, formation offsets, gamma coordination and path-following guidance (SPEC section 3)."""
