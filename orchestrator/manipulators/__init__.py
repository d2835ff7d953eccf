"""Manipulators of a running execution: timelines and events (docs/architecture.md)."""
