"""The `cranesim` command line: every argparse parser (docs/architecture.md)."""
