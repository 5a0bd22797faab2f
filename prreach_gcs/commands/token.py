"""``prreach-gcs token create|list|revoke``: the API's bearer tokens.

``create`` prints the token once, as the last line of its output; only its hash is stored.
"""

from __future__ import annotations

import argparse
import sys

from prreach_gcs.store import DEFAULT_URL, Role, create_store
from prreach_gcs.store.access import TokenError, create_token, revoke_token, tokens
from prreach_gcs.store.models import utc_now


def register(parser: argparse.ArgumentParser) -> None:
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    create = actions.add_parser("create", help="create a token and print it once")
    create.add_argument("--role", required=True, choices=[role.value for role in Role])
    create.add_argument("--name", required=True, help="unique name (used to revoke it)")
    create.add_argument("--operator", metavar="ORG", help="organisation of an operator token")
    create.add_argument("--expires-days", type=float, metavar="N", help="lifetime in days")
    listing = actions.add_parser("list", help="list tokens (never their values)")
    revoke = actions.add_parser("revoke", help="revoke a token at once")
    revoke.add_argument("name")
    for action in (create, listing, revoke):
        action.add_argument(
            "--db",
            default=DEFAULT_URL,
            help=f"SQLAlchemy URL or SQLite file path (default {DEFAULT_URL})",
        )
    create.set_defaults(func=_create)
    listing.set_defaults(func=_list)
    revoke.set_defaults(func=_revoke)


def _create(args: argparse.Namespace) -> int:
    store = create_store(args.db)
    try:
        token, value = create_token(
            store,
            name=args.name,
            role=args.role,
            operator=args.operator,
            expires_days=args.expires_days,
        )
    except TokenError as error:
        print(f"prreach-gcs token create: error: {error}", file=sys.stderr)
        return 2
    finally:
        store.dispose()
    expiry = (
        "never expires"
        if token.expires_at is None
        else f"expires {token.expires_at:%Y-%m-%d %H:%M} UTC"
    )
    org = f" of {token.operator}" if token.operator else ""
    print(f"token {token.name!r}: {token.role.value}{org}, {expiry}; shown once, store it now:")
    print(value)
    return 0


def _list(args: argparse.Namespace) -> int:
    store = create_store(args.db)
    try:
        now = utc_now()
        print(f"{'name':<24} {'role':<10} {'operator':<16} {'created (UTC)':<17} state")
        for token in tokens(store):
            if token.revoked_at is not None:
                state = f"revoked {token.revoked_at:%Y-%m-%d %H:%M}"
            elif token.expires_at is not None and token.expires_at <= now:
                state = f"expired {token.expires_at:%Y-%m-%d %H:%M}"
            elif token.expires_at is not None:
                state = f"active until {token.expires_at:%Y-%m-%d %H:%M}"
            else:
                state = "active"
            print(
                f"{token.name:<24} {token.role.value:<10} {token.operator or '-':<16} "
                f"{token.created_at:%Y-%m-%d %H:%M} {state}"
            )
    finally:
        store.dispose()
    return 0


def _revoke(args: argparse.Namespace) -> int:
    store = create_store(args.db)
    try:
        token = revoke_token(store, args.name)
    except TokenError as error:
        print(f"prreach-gcs token revoke: error: {error}", file=sys.stderr)
        return 2
    finally:
        store.dispose()
    print(f"token {token.name!r} revoked at {token.revoked_at:%Y-%m-%d %H:%M:%S} UTC")
    return 0
