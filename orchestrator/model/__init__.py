"""The system structure: SSD read, FMUs described and checked, the wiring contract (docs/architecture.md, "Layers")."""
