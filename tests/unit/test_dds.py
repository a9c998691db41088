"""The rig's Fast DDS configuration (rig_common.dds): which profile a process takes, and what the
localhost profile keeps on this host."""
import fcntl
import os
import xml.etree.ElementTree as ET

import pytest

from rig_common import dds

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


@pytest.fixture
def env(monkeypatch, tmp_path):
    for name in (dds.PROFILES_ENV, dds.RANGE_ENV, dds.PUBLICATION_MODE_ENV):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(dds, "SHARED_MEMORY", tmp_path)  # Fast DDS's ports of no domain: shared memory usable
    return monkeypatch


DOMAIN = 7
FIRST = dds.PORT_BASE + dds.DOMAIN_GAIN * DOMAIN


def port_files(shm, port: int) -> list:
    """A shared-memory port as Fast DDS leaves it in /dev/shm: segment, mutex, reader's lock file."""
    paths = [shm / f"fastrtps_port{port}", shm / f"sem.fastrtps_port{port}_mutex", shm / f"fastrtps_port{port}_el"]
    for path in paths:
        path.write_bytes(b"")
    return paths


@pytest.fixture
def ports(env, tmp_path):
    """Domain 7 with a port of a killed reader (FIRST + 11, its lock file unlocked), another domain's,
    and, once ``live()`` is called, a port in use (FIRST + 13, its lock file held as Fast DDS holds it)."""
    left = port_files(tmp_path, FIRST + 11)
    other = port_files(tmp_path, FIRST + dds.DOMAIN_GAIN + 11)
    held = []

    def live():
        port_files(tmp_path, FIRST + 13)
        held.append(open(tmp_path / f"fastrtps_port{FIRST + 13}_el"))
        fcntl.flock(held[-1], fcntl.LOCK_EX | fcntl.LOCK_NB)
    yield left, other, live
    for file in held:
        file.close()


def test_a_killed_reader_s_port_is_told_from_one_in_use(ports, tmp_path):
    _, _, live = ports
    assert dds.shared_memory_ports(DOMAIN) == ([FIRST + 11], [])
    live()
    assert dds.shared_memory_ports(DOMAIN) == ([FIRST + 11], [FIRST + 13])
    (tmp_path / f"fastrtps_port{FIRST + 15}").write_bytes(b"")  # made afresh by a writer: no reader's lock file
    port_files(tmp_path, FIRST)  # the domain's multicast port: every reader's, not one participant's
    assert dds.shared_memory_ports(DOMAIN) == ([FIRST + 11, FIRST + 15], [FIRST + 13])
    assert dds.shared_memory_ports(DOMAIN + 1) == ([FIRST + dds.DOMAIN_GAIN + 11], [])


def test_with_no_port_in_use_a_killed_reader_s_port_is_removed_and_shared_memory_used(ports, capsys):
    left, other, _ = ports
    assert dds.shared_memory_usable(DOMAIN)
    assert not any(path.exists() for path in left) and all(path.exists() for path in other)
    assert capsys.readouterr().err == ""


def test_beside_a_running_graph_a_process_goes_by_udp_and_leaves_the_port(ports, capsys, env):
    left, _, live = ports
    live()
    env.setenv("ROS_DOMAIN_ID", str(DOMAIN))
    env.setenv(dds.RANGE_ENV, "LOCALHOST")
    dds.configure()
    assert chosen() == (str(dds.LOCALHOST_PROFILES), "SUBNET")
    assert all(path.exists() for path in left)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and f"domain {DOMAIN} has 1 shared-memory port(s) of a killed process ({FIRST + 11})" in err[0]


def chosen() -> tuple[str | None, str | None]:
    return os.environ.get(dds.PROFILES_ENV), os.environ.get(dds.RANGE_ENV)


def test_on_this_host_a_graph_process_keeps_rmw_fastrtps_localhost_range_and_a_late_joiner_goes_by_udp(env):
    env.setenv(dds.RANGE_ENV, "LOCALHOST")
    dds.configure()
    assert chosen() == (str(dds.PROFILES), "LOCALHOST")
    assert os.environ[dds.PUBLICATION_MODE_ENV] == "SYNCHRONOUS"
    dds.configure(late_joiner=True)  # the operator session of a process that ran a graph before
    assert chosen() == (str(dds.LOCALHOST_PROFILES), "SUBNET")
    dds.configure(late_joiner=True)  # and one that a late joiner started
    assert chosen() == (str(dds.LOCALHOST_PROFILES), "SUBNET")
    dds.configure()  # a graph process started from a late joiner's environment
    assert chosen() == (str(dds.PROFILES), "LOCALHOST")


def test_a_graph_open_to_the_network_takes_the_rig_profile_and_the_ros_default_range(env):
    env.setenv(dds.RANGE_ENV, "LOCALHOST")
    dds.configure(late_joiner=True)
    dds.open_to_network()  # `rig --network` started by a late joiner
    assert chosen() == (None, None)
    for late_joiner in (False, True):
        dds.configure(late_joiner)
        assert chosen() == (str(dds.PROFILES), None)


def test_a_users_own_profile_and_range_and_publication_mode_are_kept(env, tmp_path):
    own = str(tmp_path / "mine.xml")
    env.setenv(dds.PROFILES_ENV, own)
    env.setenv(dds.RANGE_ENV, "LOCALHOST")
    env.setenv(dds.PUBLICATION_MODE_ENV, "ASYNCHRONOUS")
    dds.configure()
    dds.open_to_network()
    assert chosen() == (own, "LOCALHOST") and os.environ[dds.PUBLICATION_MODE_ENV] == "ASYNCHRONOUS"


def test_the_localhost_profile_is_the_rig_profile_with_udp_on_127_0_0_1_alone():
    rig, localhost = (ET.parse(path).getroot().find("f:profiles", NS)
                      for path in (dds.PROFILES, dds.LOCALHOST_PROFILES))
    assert [ET.tostring(w) for w in localhost.findall("f:data_writer", NS)] == \
        [ET.tostring(w) for w in rig.findall("f:data_writer", NS)]
    assert rig.find("f:participant", NS) is None
    participant = localhost.find("f:participant/f:rtps", NS)
    assert participant.findtext("f:useBuiltinTransports", namespaces=NS) == "false"
    used = [t.text for t in participant.findall("f:userTransports/f:transport_id", NS)]
    descriptors = {d.findtext("f:transport_id", namespaces=NS): d
                   for d in localhost.findall("f:transport_descriptors/f:transport_descriptor", NS)}
    assert [descriptors[t].findtext("f:type", namespaces=NS) for t in used] == ["UDPv4"]
    assert [a.text for a in descriptors[used[0]].findall("f:interfaceWhiteList/f:address", NS)] == ["127.0.0.1"]
    peers = participant.findall("f:builtin/f:initialPeersList/f:locator/f:udpv4/f:address", NS)
    assert [p.text for p in peers] == ["127.0.0.1"]
