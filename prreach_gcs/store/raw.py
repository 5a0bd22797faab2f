"""Reads at the driver's level, for the API's per-request validators.

A Core statement is compiled once for the store's dialect (and schema) and run on a pooled
DBAPI connection; its rows come back as the driver returns them, untyped.  That suits rows
that are compared with the ones a cached answer was built from, never interpreted: the
caller's token row, an assessment's live rows.  SQLAlchemy's per-execution work (execution
context, result metadata, type processing) was ~50 us of a ~55 us token read on SQLite, and
the read transaction's BEGIN and COMMIT ~70 us more; ``bench/bench_api.py`` measures what
that does to a whole request.
"""

from __future__ import annotations

import threading
from typing import Any, cast

from sqlalchemy import Engine
from sqlalchemy.pool import StaticPool
from sqlalchemy.sql import Executable
from sqlalchemy.sql.compiler import SQLCompiler

__all__ = ["RawReads"]

# Statements are module constants, or one per organisation for scoped ones: a bound far
# above what a deployment holds, and past it the cache starts again rather than grow.
MAX_COMPILED = 512


class RawReads:
    """Run statements on ``engine``'s pool and return the driver's rows (tuples)."""

    def __init__(self, engine: Engine) -> None:
        self._engine = engine
        self._translate = engine.get_execution_options().get("schema_translate_map")
        self._compiled: dict[Executable, SQLCompiler] = {}
        # An SQLite file: each thread keeps a connection of its own for these reads (a
        # checkout from the pool and back cost ~12 us, a token read ~20), closed when the
        # thread ends.  Not a server's connections, which the pool pings and replaces.
        self._own = engine.dialect.name == "sqlite" and not isinstance(engine.pool, StaticPool)
        self._local = threading.local()

    def rows(self, statement: Executable, **params: Any) -> list[tuple[Any, ...]]:
        """``statement``'s rows with ``params`` bound (outside a transaction on SQLite, whose
        single statements read one snapshot; in the driver's implicit one on PostgreSQL)."""
        compiled = self._compile(statement)
        bound = compiled.construct_params(params) or {}
        arguments: Any = (
            tuple(bound[name] for name in compiled.positiontup or ())
            if compiled.positional
            else bound
        )
        if self._own:
            return self._fetch(self._thread_connection(), compiled.string, arguments)
        connection = self._engine.raw_connection()
        try:
            return self._fetch(connection, compiled.string, arguments)
        finally:
            connection.close()  # back to the pool, which rolls back whatever was open

    @staticmethod
    def _fetch(connection: Any, sql: str, arguments: Any) -> list[tuple[Any, ...]]:
        cursor = connection.cursor()
        try:
            cursor.execute(sql, arguments)
            return list(cursor.fetchall())
        finally:
            cursor.close()

    def _thread_connection(self) -> Any:
        connection = getattr(self._local, "connection", None)
        if connection is None:
            connection = self._engine.raw_connection()  # made with the engine's pragmas
            connection.detach()  # this thread's from now on, not the pool's
            self._local.connection = connection
        return connection

    def _compile(self, statement: Executable) -> SQLCompiler:
        compiled = self._compiled.get(statement)
        if compiled is None:
            if len(self._compiled) >= MAX_COMPILED:
                self._compiled.clear()
            compiled = cast(
                SQLCompiler,
                statement.compile(  # type: ignore[attr-defined]
                    dialect=self._engine.dialect,
                    schema_translate_map=self._translate,
                    render_schema_translate=self._translate is not None,
                ),
            )
            self._compiled[statement] = compiled
        return compiled
