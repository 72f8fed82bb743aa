"""``python -m delta_pin`` is the ``delta-pin`` command."""

from .cli import main

raise SystemExit(main())
