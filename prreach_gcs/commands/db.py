"""``prreach-gcs db upgrade``: migrate a database to the newest schema (Alembic).

``serve`` runs the same upgrade at start; run it by hand before a rolling restart, or to
check which revision a database is at (it prints the revision either way).
"""

from __future__ import annotations

import argparse
import sys

from sqlalchemy.exc import SQLAlchemyError

from prreach_gcs.store import DEFAULT_URL, make_engine
from prreach_gcs.store.migrate import upgrade


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = "Database maintenance: 'upgrade' migrates to the newest schema."
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    upgrade_parser = actions.add_parser(
        "upgrade",
        help="migrate to the newest schema (empty, older, or pre-migration databases)",
    )
    upgrade_parser.add_argument(
        "--db",
        default=DEFAULT_URL,
        help=f"SQLAlchemy URL or SQLite file path (default {DEFAULT_URL})",
    )
    upgrade_parser.set_defaults(func=run_upgrade)


def run_upgrade(args: argparse.Namespace) -> int:
    try:
        engine = make_engine(args.db)
        try:
            revision = upgrade(engine)
        finally:
            engine.dispose()
    except (SQLAlchemyError, ValueError, OSError) as error:
        first_line = str(error).strip().splitlines()[0]  # drivers add hints on more lines
        print(f"prreach-gcs db upgrade: error: {first_line}", file=sys.stderr)
        return 2
    print(f"database at revision {revision}")
    return 0
