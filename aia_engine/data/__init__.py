"""Episode and session storage: the on-disk format (see docs/format.md)."""
