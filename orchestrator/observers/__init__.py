"""Observers of a running execution: result recording and the power-bond energy monitor (docs/architecture.md)."""
