"""The controller nodes: one executable per controller of the registry."""
