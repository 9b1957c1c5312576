"""Fault-injection suite: real processes, each fault asserting what the plant published, what /diagnostics said
and what the bag holds afterwards."""
