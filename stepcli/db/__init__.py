"""The step database as files: building, storing and listing (see docs/database.md)."""
