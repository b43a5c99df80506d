"""Whole programs built from the library: the offline replay and the demo.

They read and write files and combine every layer below; the library packages never import
them.
"""
