"""Reproductions of the source paper's figures (``marine-cas figure NAME --out DIR``)."""
