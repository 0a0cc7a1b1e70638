"""Readers of external tyre data formats."""
