"""The collision avoidance system of the paper (SPEC section 4)."""
