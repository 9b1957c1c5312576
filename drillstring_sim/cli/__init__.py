"""The ``drillstring`` command and the argument parsing every executable shares."""
