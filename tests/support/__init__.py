"""Test harnesses shared by the unit and integration tests (not part of the library)."""
