"""Real-time runs: pacing, operator input devices, the live page (docs/architecture.md)."""
