"""The collision avoidance system of the paper (docs/design.md §4)."""
