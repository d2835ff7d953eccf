"""FMU compliance checks and the libcosim runner (docs/architecture.md)."""
