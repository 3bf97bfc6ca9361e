"""A region read before the designation it is planned under (``swarm_ros.admission`` deferral).

The designation (``/swarm/master``) and the new master's regions (``/swarm/region``) travel on two
topics, so a node can read the region first. Seen in ROS lockstep (``freeze:master@20+0.5``): the old
master, resumed after SIGCONT, read region seq 11 of term 2 before the term-2 designation, rejected it as
``wrong_publisher`` for good, and the barrier waited for it at the next step until the step timeout.
Now the plan is deferred (``swarm_core.admission`` ``Verdict.DEFER``) and taken once the designation
is; one whose designation never comes is rejected as ``term_gap`` after ``DEFER_TIMEOUT_S``.

The node here is a real rclpy node (logger, timers); the writer identification (the DDS GID -> node
name lookup) is replaced by the publisher each sample is said to come from.
"""

from __future__ import annotations

import pytest

from ros_harness import Harness


@pytest.fixture
def harness():
    h = Harness(offset=61)
    yield h
    h.close()


def _designation(term: int, master: int, step: int):
    from swarm_msgs.msg import MasterDesignation

    msg = MasterDesignation(master_id=master, term=term, seed=1, reason="test")
    msg.header.frame_id = "world"
    ns = step * 50_000_000  # dt = 0.05 s
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    return msg


def _region(seq: int, planner: int, term: int):
    from geometry_msgs.msg import Point
    from swarm_msgs.msg import VirtualRegion

    msg = VirtualRegion(center=Point(x=4.0, y=4.0), radius=3.0, seq=seq, phase=VirtualRegion.PHASE_2,
                        mode=VirtualRegion.MODE_DIRECT, planner_id=planner, term=term)
    msg.header.frame_id = "world"
    return msg


def _gate(harness, publishers: dict[bytes, str]):
    from rclpy.serialization import serialize_message
    from swarm_ros import topics
    from swarm_ros.admission import Admission

    adm = Admission(harness.fake, 5, dt=0.05)
    adm._taps = {t: None for t in (topics.MASTER, topics.REGION)}  # type: ignore[dict-item]
    adm._decided = {t: set() for t in adm._taps}
    adm._identify = lambda topic, data: publishers[data]  # type: ignore[method-assign]
    got: list[tuple[str, int]] = []

    def send(topic: str, msg, publisher: str) -> None:
        data = serialize_message(msg)
        publishers[data] = publisher
        adm.admit(topic, data, lambda m: got.append((topic, int(m.term if topic == topics.MASTER else m.seq))))

    return adm, got, send


def test_a_region_read_before_its_designation_waits_for_it_and_is_then_taken(harness):
    from swarm_ros import topics

    adm, got, send = _gate(harness, {})
    send(topics.MASTER, _designation(1, 4, 311), "central")
    send(topics.REGION, _region(10, 4, 1), "robot_4")
    send(topics.REGION, _region(11, 0, 2), "robot_0")  # the new master's first plan, before its designation
    send(topics.REGION, _region(12, 0, 2), "robot_0")
    assert got == [(topics.MASTER, 1), (topics.REGION, 10)] and adm.rejected == 0  # deferred, not rejected
    send(topics.MASTER, _designation(2, 0, 406), "robot_0")  # robot_4 silent since step 400: a valid claim
    assert got[2:] == [(topics.MASTER, 2), (topics.REGION, 11), (topics.REGION, 12)]
    assert adm.rejected == 0 and adm.held is not None and adm.held.number == 2
    harness.spin_for(0.1)
    assert not adm._deferred and adm._timer is None  # nothing left waiting, the retry timer is gone


def test_a_region_whose_designation_never_comes_is_rejected_as_term_gap(harness):
    from swarm_ros import topics
    from swarm_ros.admission import DEFER_TIMEOUT_S

    adm, got, send = _gate(harness, {})
    rejected: list[tuple[str, int]] = []
    adm.on_reject = lambda topic, pub, decision, number, digest: rejected.append((decision.reason, number))
    send(topics.MASTER, _designation(1, 4, 311), "central")
    send(topics.REGION, _region(11, 0, 7), "robot_0")  # term 7: no such designation will arrive
    harness.spin_for(DEFER_TIMEOUT_S / 2)
    assert rejected == [] and got == [(topics.MASTER, 1)]
    harness.spin_until(lambda: bool(rejected), timeout=DEFER_TIMEOUT_S * 3, what="the deferred region's rejection")
    assert rejected == [("term_gap", 11)] and adm.rejected == 1 and got == [(topics.MASTER, 1)]


def test_a_deferred_region_of_a_term_that_names_another_master_is_rejected_when_it_comes(harness):
    from swarm_ros import topics

    adm, got, send = _gate(harness, {})
    rejected: list[str] = []
    adm.on_reject = lambda topic, pub, decision, number, digest: rejected.append(decision.reason)
    send(topics.MASTER, _designation(1, 4, 311), "central")
    send(topics.REGION, _region(11, 2, 2), "robot_2")  # says term 2, but term 2 will name robot_0
    send(topics.MASTER, _designation(2, 0, 406), "robot_0")
    assert got == [(topics.MASTER, 1), (topics.MASTER, 2)] and rejected == ["wrong_publisher"]
