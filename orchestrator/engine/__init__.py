"""The co-simulation master: execution, algorithms, state save and restore, interrupts (docs/architecture.md)."""
