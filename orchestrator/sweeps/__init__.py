"""Parameter sweeps: the sweep file, its cases run in parallel, operability tables (docs/architecture.md)."""
