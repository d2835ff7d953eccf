"""Reports of a finished run: plots, the 3-D replay page, video rendering (docs/architecture.md)."""
