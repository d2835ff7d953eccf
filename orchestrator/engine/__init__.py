"""The co-simulation engine: the execution, unit runtime, transfers, code generation, batching,
the algorithms, state save and restore, interrupts (docs/architecture.md#layers)."""
