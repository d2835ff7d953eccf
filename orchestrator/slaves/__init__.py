"""FMU slaves: raw FMI 2 and FMI 1 calls, direct in-process units, isolated processes (docs/architecture.md)."""
