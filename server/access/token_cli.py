"""`tankside token create NAME | list | revoke NAME`: per-person access tokens (server/access/tokens.py).

They act on the service's database (``--data`` / ``--db``, as ``tankside db``), so they work whether or
not the service runs; a running service sees a new or revoked token within two seconds. ``create``
prints the token once (or writes it to ``--output`` readable by its owner only): only its SHA-256 is
stored. The audit log names the token's owner for every change made with it.
"""

from __future__ import annotations

import argparse
import os
import sys

from controller.errors import UsageError


def register(sub: argparse._SubParsersAction) -> None:
    from server.commands import _service_options

    p = sub.add_parser("token", help="per-person access tokens: create, list, revoke (the audit log names them)")
    tsub = p.add_subparsers(dest="token_command", metavar="ACTION")
    c = tsub.add_parser("create", help="make a token for a person and print it (shown once)")
    c.add_argument("name", help="the person's name: letters, digits, '.', '_', '@', '-'")
    c.add_argument("--output", metavar="FILE", help="write the token to FILE (mode 600) instead of printing it")
    _service_options(c)
    c.set_defaults(func=run_create)
    ls = tsub.add_parser("list", help="the tokens' names, when they were made and revoked")
    _service_options(ls)
    ls.set_defaults(func=run_list)
    r = tsub.add_parser("revoke", help="revoke a person's token (its audit entries keep the name)")
    r.add_argument("name")
    _service_options(r)
    r.set_defaults(func=run_revoke)
    p.set_defaults(func=lambda a: (p.print_help(), 0)[1])


def _engine(args: argparse.Namespace):
    from server import db
    from server.commands import _settings

    settings = _settings(args)
    try:
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        db.upgrade(settings.database_url)
    except Exception as err:  # noqa: BLE001 - a database that cannot be reached or written
        raise UsageError(f"cannot open the database: {str(err).splitlines()[0]}") from None
    return db.make_engine(settings.database_url)


def run_create(args: argparse.Namespace) -> int:
    from sqlmodel import Session

    from server.access.tokens import TokenError, create_token

    engine = _engine(args)
    try:
        with Session(engine) as s:
            token = create_token(s, args.name)
    except TokenError as err:
        raise UsageError(str(err)) from None
    finally:
        engine.dispose()
    if args.output:
        fd = os.open(args.output, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(token + "\n")
        print(f"token for {args.name} written to {args.output}", file=sys.stderr)
    else:
        print(token)
        print(f"token for {args.name}: shown once; send it as 'Authorization: Bearer <token>'", file=sys.stderr)
    return 0


def run_list(args: argparse.Namespace) -> int:
    from sqlmodel import Session

    from server.access.tokens import list_tokens
    from server.models import _utc_iso

    engine = _engine(args)
    try:
        with Session(engine) as s:
            rows = list_tokens(s)
    finally:
        engine.dispose()
    if not rows:
        print("no tokens (tankside token create NAME)")
    for t in rows:
        state = f"revoked {_utc_iso(t.revoked_at)}" if t.revoked_at else "active"
        print(f"{t.name}\tcreated {_utc_iso(t.created_at)}\t{state}")
    return 0


def run_revoke(args: argparse.Namespace) -> int:
    from sqlmodel import Session

    from server.access.tokens import TokenError, revoke_token

    engine = _engine(args)
    try:
        with Session(engine) as s:
            revoke_token(s, args.name)
    except TokenError as err:
        raise UsageError(str(err)) from None
    finally:
        engine.dispose()
    print(f"token of {args.name} revoked")
    return 0
