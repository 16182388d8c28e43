"""Claims: how sweeps on one store split the work.

A sweep claims the trials it is about to run (:meth:`Claims.claim`, table ``claims``: owner and
lease expiry, taken in an ``IMMEDIATE`` transaction), keeps its claims alive with a heartbeat
(:meth:`Claims.heartbeat`), and releases them when it stores the trials. A claim whose owner
stopped renewing it (killed, crashed) expires after its lease and is taken over; one whose owner
on this host is gone is taken over at once.
"""

from __future__ import annotations

import contextlib
import os
import sqlite3
import threading
import time
from collections.abc import Iterable, Iterator

from .errors import StoreWriteError

#: default lease of a claim [s]: a sweep that stops renewing its claims for this long (killed,
#: crashed, hung) loses them to the next sweep; its heartbeat renews them every lease / 4
CLAIM_LEASE = 60.0


class Claims:
    """The claim methods of :class:`~cohesive_hopper.campaigns.store.ResultStore` (mixed into it:
    they use its connection, its write transactions and its stored-trial query)."""

    def claim(
        self,
        point_key: str,
        backend: str,
        trials: Iterable[int],
        owner: str,
        lease: float = CLAIM_LEASE,
    ) -> list[int]:
        """Claim the trials of a point that are neither stored nor claimed by a live owner.

        Taken in one IMMEDIATE transaction, so two sweeps never claim the same trial; a claim
        whose lease expired (its owner stopped renewing it) is taken over.

        Returns:
            The trial indices now claimed by ``owner``, in the order given.
        """
        want = [int(i) for i in trials]
        now = time.time()
        with self._write() as c:
            stored = self._stored(c, point_key, backend)
            held = {
                int(t): (o, e)
                for t, o, e in c.execute(
                    "SELECT trial, owner, expires FROM claims WHERE point_key=? AND backend=?",
                    (point_key, backend),
                )
            }
            dead = {o for o, _ in held.values() if o != owner and not owner_alive(o)}
            mine = [
                i
                for i in want
                if i not in stored
                and (i not in held or held[i][0] in dead | {owner} or held[i][1] < now)
            ]
            c.executemany(
                "INSERT OR REPLACE INTO claims VALUES (?, ?, ?, ?, ?)",
                [(point_key, backend, i, owner, now + lease) for i in mine],
            )
        return mine

    def release(self, owner: str) -> None:
        """Drop every claim of ``owner`` (trials it will not store)."""
        with self._write() as c:
            c.execute("DELETE FROM claims WHERE owner=?", (owner,))

    def claimed(self, point_key: str, backend: str) -> dict[int, str]:
        """Live claims of a point: trial index -> owner."""
        cur = self._conn.execute(
            "SELECT trial, owner FROM claims WHERE point_key=? AND backend=? AND expires>=?",
            (point_key, backend, time.time()),
        )
        return {int(t): str(o) for t, o in cur}

    @contextlib.contextmanager
    def heartbeat(self, owner: str, lease: float = CLAIM_LEASE) -> Iterator[None]:
        """Keep ``owner``'s claims alive while the block runs (a thread renews them every
        ``lease / 4`` seconds through its own connection); release them at the end."""
        stop = threading.Event()

        def beat() -> None:
            conn = sqlite3.connect(str(self.path), timeout=lease / 4, isolation_level=None)
            try:
                while not stop.wait(lease / 4):
                    # a missed beat only risks a duplicate computation, never a duplicate row
                    with contextlib.suppress(sqlite3.Error):
                        conn.execute(
                            "UPDATE claims SET expires=? WHERE owner=?",
                            (time.time() + lease, owner),
                        )
            finally:
                conn.close()

        th = threading.Thread(target=beat, name="claims-heartbeat", daemon=True)
        th.start()
        try:
            yield
        finally:
            stop.set()
            th.join()
            with contextlib.suppress(StoreWriteError):
                self.release(owner)


def owner_alive(owner: str) -> bool:
    """Whether a claim's owner (``host:pid:nonce``) may still be running.

    An owner on this host whose process is gone (killed, crashed) is dead now, so a resume
    right after a ``kill -9`` does not wait out the lease; an owner elsewhere counts as alive
    until its lease expires.
    """
    import socket

    host, _, rest = owner.partition(":")
    pid = rest.partition(":")[0]
    if host != socket.gethostname() or not pid.isdigit():
        return True
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, but not ours to signal
        return True
    return True
