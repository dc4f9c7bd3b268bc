"""The command line's address before app/server/: ``app.cli:main`` and ``python -m app.cli``.

An install made before the move has a ``wmr-lab`` script that imports ``app.cli:main``; this keeps it
(and ``python -m app.cli``) working until it is installed again. The command line is
:mod:`app.server.cli`.
"""

from __future__ import annotations

from .server.cli import main

__all__ = ["main"]

if __name__ == "__main__":
    raise SystemExit(main())
