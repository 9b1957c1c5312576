"""``python -m drillstring_sim.cli``: the ``drillstring`` command from these sources."""

from drillstring_sim.cli.main import main

raise SystemExit(main())
