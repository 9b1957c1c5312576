"""Files a run leaves: MCAP bags (read, write, verify), Rerun recordings, plots.  No nodes."""
