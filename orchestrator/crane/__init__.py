"""All that the generic engine must not know about the crane: catalogue, builds, shipped systems, KPIs, export."""
