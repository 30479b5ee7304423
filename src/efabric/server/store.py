"""The job and token tables (SQLAlchemy 2; SQLite by default, any URL SQLAlchemy knows)."""

from __future__ import annotations

import hashlib
import json
import secrets
from datetime import UTC, datetime

from sqlalchemy import (
    JSON,
    DateTime,
    Float,
    ForeignKey,
    Integer,
    String,
    create_engine,
    event,
    func,
    select,
    update,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, sessionmaker

RECEIVING, QUEUED, RUNNING, DONE, FAILED, CANCELLED, INTERRUPTED = (
    "receiving", "queued", "running", "done", "failed", "cancelled", "interrupted")
ACTIVE = (QUEUED, RUNNING)


def now() -> datetime:
    return datetime.now(UTC)


def token_hash(token: str) -> str:
    """What is stored of a token: its SHA-256, hex."""
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


class Base(DeclarativeBase):
    pass


class TokenRow(Base):
    __tablename__ = "tokens"
    hash: Mapped[str] = mapped_column(String(64), primary_key=True)
    owner: Mapped[str] = mapped_column(String(200))
    created: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=now)


class JobRow(Base):
    __tablename__ = "jobs"
    number: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    id: Mapped[str] = mapped_column(String(32), unique=True, index=True)
    owner: Mapped[str] = mapped_column(String(200), index=True)
    label: Mapped[str] = mapped_column(String(200))
    scene: Mapped[str] = mapped_column(String(500))  # the scene file's path inside the bundle
    status: Mapped[str] = mapped_column(String(16), default=QUEUED, index=True)
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    error: Mapped[str | None] = mapped_column(String(2000), nullable=True)
    created: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=now)
    started: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    finished: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    frames: Mapped[int] = mapped_column(Integer, default=0)
    attempts: Mapped[int] = mapped_column(Integer, default=0)  # worker processes started for it
    summary: Mapped[dict | None] = mapped_column(JSON, nullable=True)


class LinkRow(Base):
    __tablename__ = "links"
    hash: Mapped[str] = mapped_column(String(64), primary_key=True)
    job: Mapped[int] = mapped_column(ForeignKey("jobs.number", ondelete="CASCADE"), index=True)


def _sqlite_pragmas(connection, _record) -> None:
    """Several processes write the table (the server, its workers): WAL lets readers go on."""
    cursor = connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA busy_timeout=30000")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.close()


class Store:
    """The database of one server and its workers: tokens, jobs, read links."""

    def __init__(self, url: str):
        sqlite = url.startswith("sqlite")
        self.engine = create_engine(url, connect_args={"timeout": 30, "check_same_thread": False} if sqlite
                                    else {}, json_serializer=json.dumps)
        if sqlite:
            event.listen(self.engine, "connect", _sqlite_pragmas)
        Base.metadata.create_all(self.engine)
        self.session = sessionmaker(self.engine, expire_on_commit=False)

    def close(self) -> None:
        self.engine.dispose()

    def create_token(self, owner: str) -> str:
        """A new random token for `owner`; only its hash is kept."""
        token = secrets.token_urlsafe(32)
        with self.session.begin() as s:
            s.add(TokenRow(hash=token_hash(token), owner=owner))
        return token

    def owner(self, token: str) -> str | None:
        with self.session() as s:
            row = s.get(TokenRow, token_hash(token))
            return None if row is None else row.owner

    def add_job(self, owner: str, label: str, scene: str) -> JobRow:
        with self.session.begin() as s:
            row = JobRow(id=secrets.token_urlsafe(6), owner=owner, label=label, scene=scene, status=RECEIVING)
            s.add(row)
        return row

    def job(self, job_id: str) -> JobRow | None:
        with self.session() as s:
            return s.scalar(select(JobRow).where(JobRow.id == job_id))

    def job_by_number(self, number: int) -> JobRow | None:
        with self.session() as s:
            return s.get(JobRow, number)

    def jobs(self, owner: str, offset: int, limit: int) -> tuple[list[JobRow], int]:
        """The owner's jobs, newest first, and how many there are."""
        with self.session() as s:
            total = s.scalar(select(func.count()).select_from(JobRow).where(JobRow.owner == owner))
            rows = s.scalars(select(JobRow).where(JobRow.owner == owner).order_by(JobRow.number.desc())
                             .offset(offset).limit(limit)).all()
            return list(rows), int(total or 0)

    def set(self, number: int, when: tuple[str, ...] | None = None, **values) -> bool:
        """Update a job's columns, only if its status is one of `when` (None: any); whether it did."""
        query = update(JobRow).where(JobRow.number == number)
        if when is not None:
            query = query.where(JobRow.status.in_(when))
        with self.session.begin() as s:
            return s.execute(query.values(**values)).rowcount > 0

    def delete_job(self, number: int) -> None:
        with self.session.begin() as s:
            s.execute(LinkRow.__table__.delete().where(LinkRow.job == number))
            s.execute(JobRow.__table__.delete().where(JobRow.number == number))

    def next_queued(self, rerun: bool) -> JobRow | None:
        """The oldest job waiting to run (with `rerun`, an interrupted one too)."""
        waiting = (QUEUED, INTERRUPTED) if rerun else (QUEUED,)
        with self.session() as s:
            return s.scalar(select(JobRow).where(JobRow.status.in_(waiting)).order_by(JobRow.number).limit(1))

    def mark_interrupted(self) -> int:
        """Jobs left running by a server that died: interrupted (their attempts start again)."""
        with self.session.begin() as s:
            return s.execute(update(JobRow).where(JobRow.status == RUNNING)
                             .values(status=INTERRUPTED, attempts=0)).rowcount

    def receiving(self) -> list[JobRow]:
        """Jobs whose bundle is being received and checked (not yet queued)."""
        with self.session() as s:
            return list(s.scalars(select(JobRow).where(JobRow.status == RECEIVING)).all())

    def create_link(self, number: int) -> str:
        token = secrets.token_urlsafe(24)
        with self.session.begin() as s:
            s.add(LinkRow(hash=token_hash(token), job=number))
        return token

    def link_job(self, token: str) -> int | None:
        """The job number a read token opens, if any."""
        with self.session() as s:
            row = s.get(LinkRow, token_hash(token))
            return None if row is None else row.job
