"""A test session's ROS 2 domains, each claimed so that no other session on the machine uses it:
an exclusive, non-blocking flock on a lock file per domain, held while the session runs (the kernel
lets it go when the process ends, however it ends). A domain another session holds is passed over."""
from __future__ import annotations

import fcntl
from pathlib import Path
from typing import IO

LOCK_DIR = Path("/tmp")
LAST_DOMAIN = 232
"""Fast DDS's highest domain id: its ports (7400 + 250 x domain + offsets) stay within 65535."""
HAND_RUNS = range(180, 190)
"""Kept for runs by hand (the developers' guide: ROS_DOMAIN_ID=180-189), never claimed by a session."""
DOMAINS = tuple(d for d in range(1, LAST_DOMAIN + 1) if d not in HAND_RUNS)
"""What a session may claim: not 0, every ROS user's default."""
SPARES = 3
"""Domains a session claims besides its own, for graphs and daemons of a test's own (test_operate's
two, test_daemon's): apart, so that a daemon one of them leaves running is not in another's."""
SPARES_ENV = "RIG_TEST_SPARE_DOMAINS"
"""The environment variable that lists the session's spare domains, comma-separated."""


class NoDomainLeft(RuntimeError):
    pass


def lock_path(domain: int, lock_dir: Path = LOCK_DIR) -> Path:
    return lock_dir / f"rig_test_domain_{domain}.lock"


def claim(start: int, lock_dir: Path = LOCK_DIR, domains: tuple[int, ...] = DOMAINS) -> tuple[int, IO]:
    """The first of ``domains``, from index ``start`` on (wrapping round), that no other holder has
    locked, and its lock file, open and locked: the claim lasts until the file is closed."""
    for i in range(len(domains)):
        domain = domains[(start + i) % len(domains)]
        held = lock_path(domain, lock_dir).open("a")
        try:
            fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            held.close()
            continue
        return domain, held
    raise NoDomainLeft(f"every ROS 2 domain of {domains[0]}-{domains[-1]} is held by another test session "
                       f"(lock files rig_test_domain_<id>.lock in {lock_dir})")


def spare(index: int) -> str:
    """The session's spare domain ``index`` (0 to SPARES - 1), as ROS_DOMAIN_ID takes it."""
    import os

    return os.environ[SPARES_ENV].split(",")[index]
