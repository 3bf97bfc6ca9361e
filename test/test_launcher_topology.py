"""scripts/launcher/ without starting anything: placement of the processes on hosts, each one's DDS
environment, the UDPv4-only profile, names unique per run, and the clear errors (no root, bad K)."""

from __future__ import annotations

import argparse
import ipaddress
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
sys.path.insert(0, str(ROOT / "src" / "swarm_core"))

from launcher import dds_profile, hosts, topology  # noqa: E402
from swarm_core.errors import ConfigError  # noqa: E402

NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


def test_profile_is_udpv4_only_on_one_address(tmp_path):
    path = dds_profile.write_profile(tmp_path / "h.xml", "10.200.3.2")
    root = ET.parse(path).getroot()
    part = root.find(f"{NS}profiles/{NS}participant")
    assert part.get("is_default_profile") == "true"
    assert part.find(f"{NS}rtps/{NS}useBuiltinTransports").text == "false"
    desc = root.find(f"{NS}profiles/{NS}transport_descriptors/{NS}transport_descriptor")
    assert desc.find(f"{NS}type").text == "UDPv4"
    assert [a.text for a in desc.find(f"{NS}interfaceWhiteList")] == ["10.200.3.2"]
    env = dds_profile.profile_env(path)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"  # LOCALHOST would bring rmw's own SHM back
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(path)
    size = dds_profile.socket_buffer_bytes()  # a large swarm's per-step burst must fit the socket buffers
    assert 0 < size <= dds_profile.SOCKET_BUFFER_BYTES
    assert desc.find(f"{NS}receiveBufferSize").text == desc.find(f"{NS}sendBufferSize").text == str(size)
    writer = root.find(f"{NS}profiles/{NS}data_writer")  # every writer's default: a loss repaired in 0.1 s, not 3 s
    assert writer.get("is_default_profile") == "true"
    period = writer.find(f"{NS}times/{NS}heartbeatPeriod")
    assert (int(period.find(f"{NS}sec").text), int(period.find(f"{NS}nanosec").text)) == (0, 100_000_000)  # N = 0


@pytest.mark.parametrize(("n", "period_ns"), [(0, 100_000_000), (300, 100_000_000), (301, 3_000_000_000),
                                              (1000, 3_000_000_000)])
def test_heartbeat_period_by_swarm_size(tmp_path, n, period_ns):
    """A lost reliable sample is repaired after one heartbeat period: 0.1 s up to N = 300; larger swarms keep Fast
    DDS's 3 s (shorter periods flooded world_sim's socket with heartbeats at N = 1000)."""
    assert round(dds_profile.heartbeat_period_s(n) * 1e9) == period_ns
    root = ET.parse(dds_profile.write_profile(tmp_path / "h.xml", "127.0.0.1", n_agents=n)).getroot()
    writer = root.find(f"{NS}profiles/{NS}data_writer")
    assert writer.get("is_default_profile") == "true"  # every writer of the participant starts from it
    hb = writer.find(f"{NS}times/{NS}heartbeatPeriod")
    assert int(hb.find(f"{NS}sec").text) * 10**9 + int(hb.find(f"{NS}nanosec").text) == period_ns
    assert 0 <= int(hb.find(f"{NS}nanosec").text) < 10**9


def test_names_are_unique_per_run_and_fit_interface_names(monkeypatch):
    monkeypatch.setattr(hosts, "check_available", lambda: None)
    monkeypatch.setattr(hosts, "_routed_prefixes", lambda: [])
    a, b = hosts.HostNetwork.plan(8, tag="32767"), hosts.HostNetwork.plan(8, tag="4711")
    assert a.subnet != b.subnet and a.bridge != b.bridge and a.namespace(0) != b.namespace(0)
    for net in (a, b):
        names = [net.bridge] + [net.veth(i) for i in range(8)]
        assert all(len(n) <= 15 for n in names), names
        assert net.address(0).endswith(".1") and net.address(7).endswith(".8") and net.bridge_address.endswith(".254")
        assert net.wrap(3, ["x", "y"]) == ["ip", "netns", "exec", net.namespace(3), "x", "y"]


def test_subnet_skips_what_is_routed(monkeypatch):
    taken = ipaddress.IPv4Network("10.128.5.0/24")
    monkeypatch.setattr(hosts, "_routed_prefixes", lambda: [taken, ipaddress.IPv4Network("0.0.0.0/0")])
    assert hosts.free_subnet(5) == ipaddress.IPv4Network("10.128.6.0/24")


def test_placement_and_environment(monkeypatch, tmp_path):
    monkeypatch.setattr(topology, "check_available", lambda: None)
    topo = topology.Topology(4, "simple", tag="99")
    net = hosts.HostNetwork(tag="99", k=4, subnet=ipaddress.IPv4Network("10.150.1.0/24"))
    topo.net = net
    for i in range(4):
        topo._profiles[i] = dds_profile.write_profile(tmp_path / f"host{i}.xml", net.address(i))
    base = {"PATH": "/bin", "ROS_DISCOVERY_SERVER": "1.2.3.4:5", "FASTRTPS_DEFAULT_PROFILES_FILE": "/user.xml",
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": "7"}
    hosts_of = {}
    for name in ["world_sim", "central"] + [f"robot_{i}" for i in range(5)]:
        cmd, env, hosts_of[name] = topo.place(name, ["exe"], base)
        assert cmd == ["ip", "netns", "exec", net.namespace(hosts_of[name]), "exe"]
        assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(tmp_path / f"host{hosts_of[name]}.xml")
        assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and env["ROS_DOMAIN_ID"] == "7"
        assert "ROS_DISCOVERY_SERVER" not in env  # simple discovery: the user's server setting is not inherited
    assert hosts_of == {"world_sim": 0, "central": 0, "robot_0": 1, "robot_1": 2, "robot_2": 3, "robot_3": 1,
                        "robot_4": 2}


def test_one_host_and_no_hosts(monkeypatch):
    monkeypatch.setattr(topology, "check_available", lambda: None)
    one = topology.Topology(1, "simple", tag="5")
    assert [one.host_of(n) for n in ("world_sim", "robot_0", "robot_1")] == [0, 0, 0]
    none = topology.Topology(0, "simple", tag="5")
    cmd, env, host = none.place("robot_0", ["exe"], {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                                                     "FASTRTPS_DEFAULT_PROFILES_FILE": "/user.xml"})
    assert cmd == ["exe"] and host == 0 and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/user.xml"  # without --hosts a user's profile is kept


def test_transport_on_this_host(tmp_path):
    assert topology.Topology(0, "simple", tag="5", n_agents=topology.UDP_FROM_N - 1).transport == "shm"
    assert topology.Topology(0, "simple", tag="5", n_agents=topology.UDP_FROM_N).transport == "udp"  # auto
    assert topology.Topology(0, "simple", tag="5", transport="shm", n_agents=1000).transport == "shm"
    udp = topology.Topology(0, "simple", tag="5", transport="udp", n_agents=1000)
    assert udp.transport == "udp"
    lines = udp.start(tmp_path)
    assert any("UDPv4 on the loopback only" in line for line in lines), lines
    path = tmp_path / "dds" / "loopback.xml"
    hb = ET.parse(path).getroot().find(f"{NS}profiles/{NS}data_writer/{NS}times/{NS}heartbeatPeriod")
    assert hb.find(f"{NS}sec").text == "3"  # the run's N reaches the profile (N = 1000: Fast DDS's period)
    desc = ET.parse(path).getroot().find(f"{NS}profiles/{NS}transport_descriptors/{NS}transport_descriptor")
    assert [a.text for a in desc.find(f"{NS}interfaceWhiteList")] == ["127.0.0.1"]
    base = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "FASTRTPS_DEFAULT_PROFILES_FILE": "/user.xml",
            "ROS_STATIC_PEERS": "10.0.0.9", "ROS_LOCALHOST_ONLY": "1"}
    for env in (udp.place("robot_0", ["exe"], base)[1], udp.launcher_env(base)):
        assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(path)
        assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and "ROS_STATIC_PEERS" not in env
        assert "ROS_LOCALHOST_ONLY" not in env  # rcl would ignore the range and bring shared memory back
    assert udp.place("robot_0", ["exe"], base)[0] == ["exe"] and udp.stop() == []


def test_errors_are_one_clear_line(monkeypatch):
    monkeypatch.setattr(hosts.os, "geteuid", lambda: 1000)
    with pytest.raises(ConfigError) as err:
        topology.Topology(4, "simple")
    assert str(err.value).startswith("--hosts: network namespaces need root") and "Fix:" in str(err.value)
    with pytest.raises(ConfigError, match="--hosts"):
        topology.Topology(-1, "simple")
    with pytest.raises(ConfigError, match="--discovery"):
        topology.Topology(0, "gossip")
    with pytest.raises(ConfigError, match="--transport"):
        topology.Topology(0, "simple", transport="carrier-pigeon")
    monkeypatch.setattr(topology, "check_available", lambda: None)
    with pytest.raises(ConfigError, match="--transport: shm with --hosts"):
        topology.Topology(2, "simple", transport="shm")
    monkeypatch.setattr(hosts.os, "geteuid", lambda: 0)
    monkeypatch.setattr(hosts, "_routed_prefixes", lambda: [])
    with pytest.raises(ConfigError, match="out of range"):
        hosts.HostNetwork.plan(0, tag="1")


def test_launcher_accepts_the_options():
    spec_args = argparse.ArgumentParser()
    topology.add_arguments(spec_args)
    ns = spec_args.parse_args(["--hosts", "3", "--discovery", "server"])
    assert (ns.hosts, ns.discovery, ns.transport) == (3, "server", "auto")
    assert spec_args.parse_args(["--transport", "udp"]).transport == "udp"
