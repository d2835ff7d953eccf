"""Scenario files run end to end: the scenario reader, the Simulation API, libcosim scenarios, results folders."""
