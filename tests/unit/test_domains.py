"""tests/domains.py: a test session claims ROS 2 domains that no other session holds."""
import subprocess
import sys

import domains
import pytest

HOLD = """
import fcntl, sys
held = open(sys.argv[1], "a")
fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
print("held", flush=True)
sys.stdin.read()
"""
"""Another session: holds the lock file it is given until its stdin closes."""


def test_a_domain_another_process_holds_is_passed_over_until_it_ends(tmp_path):
    other = subprocess.Popen([sys.executable, "-c", HOLD, str(domains.lock_path(5, tmp_path))],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert other.stdout.readline() == "held\n"
        domain, held = domains.claim(0, tmp_path, (5, 6))
        assert domain == 6
        held.close()
    finally:
        other.stdin.close()
        other.wait(timeout=30)
    domain, held = domains.claim(0, tmp_path, (5, 6))  # the other session's end freed its domain
    assert domain == 5
    held.close()


def test_claims_of_one_process_differ_and_a_closed_claim_is_free_again(tmp_path):
    claims = [domains.claim(2, tmp_path, (1, 2, 3)) for _ in range(3)]
    assert [domain for domain, _ in claims] == [3, 1, 2]  # from the start index on, wrapping round
    with pytest.raises(domains.NoDomainLeft, match="every ROS 2 domain of 1-3 is held"):
        domains.claim(0, tmp_path, (1, 2, 3))
    claims[0][1].close()
    again, held = domains.claim(0, tmp_path, (1, 2, 3))
    assert again == 3
    for _, lock in [*claims[1:], (again, held)]:
        lock.close()


def test_the_domains_a_session_may_claim():
    assert 0 not in domains.DOMAINS and max(domains.DOMAINS) == domains.LAST_DOMAIN == 232
    assert not set(domains.HAND_RUNS) & set(domains.DOMAINS)
