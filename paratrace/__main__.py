"""``python -m paratrace`` is the ``paratrace`` command."""

from paratrace.app.cli import main

raise SystemExit(main())
