"""scripts/report.py: every figure from a recorded bag, with the expected series; bad bags fail cleanly."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from report_fixture import FIGURE_NAMES, FixtureRun, report_module, write_mission_bag

from swarm_core.results.run_summary import summary_from_run

ROOT = Path(__file__).resolve().parents[1]
report = report_module()


@pytest.fixture(scope="module")
def ok_run(tmp_path_factory) -> FixtureRun:
    return write_mission_bag(tmp_path_factory.mktemp("ok_run"), n_agents=6, seed=3)


@pytest.fixture(scope="module")
def failed_run(tmp_path_factory) -> FixtureRun:
    return write_mission_bag(tmp_path_factory.mktemp("failed_run"), n_agents=4, seed=5, fail=True, with_summary=False)


@pytest.fixture(scope="module")
def ok_report(ok_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("ok_report")
    run, figures, md = report.make_report(ok_run.run_dir, out)
    return run, figures, md, out


def test_every_figure_written_and_embedded(ok_report) -> None:
    _run, figures, md, out = ok_report
    assert set(figures) == FIGURE_NAMES
    text = md.read_text()
    for name in FIGURE_NAMES:
        png = out / f"{name}.png"
        assert png.is_file() and png.stat().st_size > 10_000, name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"![{name}]({name}.png)" in text
    assert (out / "phase2_map.svg").is_file()
    assert "Mission succeeded" in text
    assert "| figure | unit | summary.json | from the bag |" in text
    assert "## Recorded topics" in text
    assert "| `/robot_*/scan` (6 robots) | sensor_msgs/msg/LaserScan | " in text and "best_effort, volatile, 5" in text


def test_phase1_series_match_the_recorded_plan(ok_report, ok_run) -> None:
    run, figures, _md, _out = ok_report
    pack = figures["phase1_packing"].series
    center, radius = pack["circle"]
    assert np.allclose(center, ok_run.region_centers[0]) and radius == 8.5
    assert pack["triangles"].shape == (2 * 49 * 49, 3, 2)
    tri_centroids = pack["triangles"].mean(axis=1)
    assert np.all(np.linalg.norm(tri_centroids - center, axis=1) < radius)
    assert np.allclose(pack["goals"], ok_run.goals)
    assert set(pack["chosen_segments"]) == {1, 3}
    assert sum(len(sel) for _seg, sel in pack["zooms"]) == ok_run.n_agents
    traj = figures["phase1_trajectories"].series
    assert len(traj["trajectories"]) == ok_run.n_agents
    assert np.allclose(traj["starts"], ok_run.positions[0])
    # every agent ends Phase 1 at its goal (within the repulsion offset)
    ends = np.array([t[-1] for t in traj["trajectories"]])
    assert np.max(np.linalg.norm(ends - ok_run.goals, axis=1)) < 0.02
    assert traj["t_end"] == pytest.approx(run.phase_start(3))


def test_phase2_series_one_trajectory_per_agent_one_circle_per_plan(ok_report, ok_run) -> None:
    _run, figures, _md, _out = ok_report
    s = figures["phase2_map"].series
    recorded = np.stack(ok_run.positions)
    assert len(s["trajectories"]) == ok_run.n_agents
    for i, traj in enumerate(s["trajectories"]):
        assert np.allclose(traj, recorded[:, i, :])
    assert len(s["circles"]) == len(ok_run.region_centers) > 10
    assert np.allclose(np.array([c for c, *_ in s["circles"]]), np.array(ok_run.region_centers))
    assert [seq for _c, _r, seq, _m in s["circles"]] == list(range(1, len(ok_run.region_centers) + 1))
    assert s["master_id"] == ok_run.master_id
    assert 2 <= len(s["outlines"]) <= report.OUTLINE_SNAPSHOTS
    times = [t for t, _ in s["outlines"]]
    assert times == sorted(times)
    assert len(s["obstacles"]) == 3 and np.allclose(s["target"], [45.0, 45.0])


def test_distance_error_and_fragility_series(ok_report, ok_run) -> None:
    run, figures, _md, _out = ok_report
    recorded = np.stack(ok_run.positions)
    d = figures["distance"].series
    assert len(d["distance"]) == ok_run.n_agents
    expected = np.linalg.norm(np.diff(recorded, axis=0), axis=2).sum(axis=0)
    assert np.allclose([series[-1] for series in d["distance"]], expected)
    assert np.all(np.diff(np.stack(d["distance"]), axis=1) >= 0)
    fe = figures["formation_error"].series
    t_e, e = fe["E"]
    t_s, es = fe["E_s"]
    assert len(t_e) == len(recorded) - 1  # goals in force from step 1 (one-step latency)
    assert e[0] > 1.0 and e[-1] < 0.01  # starts far from the goals, ends on them
    assert len(t_s) > 10 and es[-1] < 0.01 and es[0] > 1.0
    fr = figures["fragility"].series
    assert fr["strain_tolerance"] == pytest.approx(0.02)
    assert fr["speed_spread_tolerance"] == pytest.approx(0.25)
    assert fr["t_broken"] is None
    t_strain, strain = fr["strain"]
    assert len(t_strain) > 100 and np.all(strain < 0.02)


def test_failed_mission_report_says_why(failed_run, tmp_path) -> None:
    assert failed_run.final_phase == 5 and "obstacle" in failed_run.failure_reason
    run, figures, md = report.make_report(failed_run.bag_dir, tmp_path / "rep")
    text = md.read_text()
    assert "Mission FAILED" in text
    assert failed_run.failure_reason in text
    assert "no summary.json" in text  # computed from the bag alone
    assert figures["fragility"].series["t_broken"] is not None
    assert len(figures["phase2_map"].series["trajectories"]) == 4
    for name in FIGURE_NAMES:
        assert (tmp_path / "rep" / f"{name}.png").is_file()


def test_mcap_file_path_and_default_out_dir(ok_run) -> None:
    mcap = next(ok_run.bag_dir.glob("*.mcap"))
    assert report.default_out_dir(mcap) == ok_run.run_dir / "report"
    assert report.default_out_dir(ok_run.run_dir) == ok_run.run_dir / "report"
    run = report.load_run(mcap)
    assert run.n_agents == ok_run.n_agents and run.seed == ok_run.seed  # summary.json found beside the bag


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "report.py"), *args], capture_output=True,
                          text=True, timeout=120)


def test_cli_writes_report_and_prints_where(ok_run, tmp_path) -> None:
    res = _cli(str(ok_run.run_dir), "--out", str(tmp_path / "cli"), "--no-svg")
    assert res.returncode == 0, res.stderr
    assert "Mission succeeded" in res.stdout and str(tmp_path / "cli" / "report.md") in res.stdout
    assert not list((tmp_path / "cli").glob("*.svg"))


@pytest.mark.damaged_bags
@pytest.mark.parametrize("case", ["missing", "empty_dir", "empty_file", "truncated", "no_messages", "not_mcap"])
def test_bad_bags_give_one_line_error_exit_2(case: str, ok_run, tmp_path) -> None:
    from swarm_core.results.bagio import BagWriter, qos_dict

    target = tmp_path / case
    if case == "empty_dir":
        target.mkdir()
    elif case == "empty_file":
        target.mkdir()
        (target / "bag_0.mcap").write_bytes(b"")
    elif case == "truncated":
        shutil.copytree(ok_run.bag_dir, target)
        mcap = next(target.glob("*.mcap"))
        data = mcap.read_bytes()
        mcap.write_bytes(data[: len(data) // 2])
    elif case == "no_messages":
        with BagWriter(target) as bag:
            bag.add_topic("/swarm/poses", "geometry_msgs/msg/PoseArray", [qos_dict()])
    elif case == "not_mcap":
        target.mkdir()
        (target / "bag_0.mcap").write_text("this is not a bag\n" * 10)
    res = _cli(str(target), "--out", str(tmp_path / "out"))
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.stderr and lines[0].startswith("report: error: ")
    assert "Fix:" in lines[0]
    assert not (tmp_path / "out" / "report.md").exists()


def test_mission_failed_before_first_step_still_reports_why(tmp_path) -> None:
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Point
    from std_msgs.msg import Header
    from swarm_msgs.msg import MissionStatus, ObstacleMap

    from report_fixture import LATCHED, RELIABLE, _Recorder

    run = FixtureRun(tmp_path, tmp_path / "bag", 4, 1, True, 0.05)
    rec = _Recorder(run.bag_dir, run)
    rec.add("/world/obstacles", "swarm_msgs/msg/ObstacleMap", LATCHED)
    rec.add("/swarm/status", "swarm_msgs/msg/MissionStatus", RELIABLE)
    rec.add("/swarm/poses", "geometry_msgs/msg/PoseArray", RELIABLE)
    for i in range(4):
        rec.add(f"/robot_{i}/scan", "sensor_msgs/msg/LaserScan", RELIABLE)
    rec.write("/world/obstacles", ObstacleMap(header=Header(frame_id="world"), scenario="open_field",
                                             target=Point(x=100.0, y=100.0)), 0.0)
    reason = "discovery timeout after 60 s: still missing robot_0"
    rec.write("/swarm/status", MissionStatus(header=Header(stamp=Time(), frame_id="world"), phase=5,
                                             phase_name="failed", failure_reason=reason), 0.0)
    rec.bag.close()
    res = _cli(str(tmp_path), "--out", str(tmp_path / "rep"))
    assert res.returncode == 0, res.stderr
    assert reason in res.stdout
    text = (tmp_path / "rep" / "report.md").read_text()
    assert "Mission FAILED at t = 0.0 s" in text and reason in text
    assert "open_field, N = 4" in text  # N from the /robot_<i>/ namespaces when no pose was recorded
    for name in FIGURE_NAMES:
        assert (tmp_path / "rep" / f"{name}.png").is_file()


def test_report_from_headless_mission_matches_its_own_summary(tmp_path) -> None:
    """The real algorithms (HeadlessMission, narrow_corners, N = 10): figures and the summary the
    report computes from the bag agree with what the mission measured in-process."""
    from report_fixture import write_headless_bag

    run_rec, mission = write_headless_bag(tmp_path / "run", "narrow_corners", 10, 1)
    assert mission["reached_target"], mission["failure_reason"]
    run, figures, md = report.make_report(run_rec.run_dir, tmp_path / "rep")
    computed = summary_from_run(run)
    for key in ("reached_target", "final_phase", "phase1_time_s", "phase1_forming_time_s", "phase2_time_s",
                "total_time_s", "regions", "master_id", "agents", "seed", "scenario"):
        assert computed[key] == pytest.approx(mission[key], abs=1e-9), key
    for key in ("max_strain", "max_speed_spread", "mean_formation_error_phase2", "mean_shape_error_phase2"):
        assert computed[key] == pytest.approx(mission[key], rel=1e-6, abs=1e-12), key
    assert np.allclose([d[-1] for d in figures["distance"].series["distance"]], mission["distance_per_agent"])
    s = figures["phase2_map"].series
    assert len(s["trajectories"]) == 10 and len(s["circles"]) == mission["regions"]
    assert s["master_id"] == mission["master_id"]
    assert "Mission succeeded" in md.read_text()
