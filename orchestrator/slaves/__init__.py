"""FMU slaves: raw FMI 2 and FMI 1 calls, direct in-process units, isolated processes, scripted
slaves for tests, and the protocol they share (docs/architecture.md)."""
