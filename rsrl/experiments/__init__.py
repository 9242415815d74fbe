"""Experiments as data: the registry file(s) and their loader."""
