"""Shared glue of the swarm's nodes: mission parameters, sim-time default, Jazzy-style ``main``.

Every node of the system (agents, central) loads the same scenario from the same four ROS
parameters, so they agree on Params, N and the seed without any extra topic:

* ``scenario`` (string): built-in name (``swarm_core/scenarios/<name>.yaml``) or a YAML path;
* ``n_agents`` (int): number of agents N, 0 = the scenario file's;
* ``seed`` (int): mission seed, -1 = the scenario file's;

(defaults: ``swarm_core.launch_defaults``, the same as the launcher's and the launch file's)
* ``overrides`` (string): a YAML mapping of Params fields, e.g. ``"{v_max: 1.0, dt: 0.05}"``.

Bad values raise :class:`~swarm_core.errors.ConfigError`; :func:`run_node_main` prints it as one
line and exits with code 2 (no traceback).
"""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
from typing import Any, Callable, Sequence

import rclpy
import yaml
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from swarm_core import launch_defaults
from swarm_core.errors import ConfigError
from swarm_core.timed_plan import check_ros_timing
from swarm_core.scenario import Scenario, builtin_scenarios, load_scenario
from swarm_core.strategies import check_ros_supported

from swarm_ros import dds_log, startup_gate

#: Exit code for bad parameters / scenario (command-line usage error).
EXIT_CONFIG = 2
#: Exit code for a mission failure detected by the node (e.g. no free circle in Phase 1).
EXIT_FAILURE = 1

def default_sim_time(node: Node) -> None:
    """Make ``use_sim_time`` default to true unless the user set it (command line or params file).

    rclpy declares ``use_sim_time`` false by default; the swarm runs on the sim's ``/clock``.
    """
    if "use_sim_time" not in node._parameter_overrides:  # noqa: SLF001 (only place rclpy keeps them)
        node.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])


def parse_overrides(text: str, field: str = "overrides") -> dict[str, Any]:
    """Parse the ``overrides`` parameter: empty, or a YAML mapping of Params fields."""
    if not text.strip():
        return {}
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(field, f"not valid YAML ({str(exc).splitlines()[0]})",
                          "pass a mapping such as overrides:=\"{v_max: 1.0, dt: 0.05}\"") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(field, f"expected a YAML mapping of parameter names to values, got {type(data).__name__}",
                          "pass a mapping such as overrides:=\"{v_max: 1.0}\"")
    return data


def declare_mission(node: Node) -> Scenario:
    """Declare and validate ``scenario``, ``n_agents``, ``seed``, ``overrides``; load the scenario."""
    name = node.declare_parameter("scenario", launch_defaults.SCENARIO).value
    n_agents = node.declare_parameter("n_agents", launch_defaults.N_AGENTS).value
    seed = node.declare_parameter("seed", launch_defaults.SEED).value
    overrides = parse_overrides(node.declare_parameter("overrides", "").value)
    if not isinstance(name, str) or not name:
        raise ConfigError("scenario", "is empty", f"use one of: {', '.join(builtin_scenarios())} or a YAML path")
    if n_agents < 0:
        raise ConfigError("n_agents", f"must be >= 0, got {n_agents}", "pass n_agents:=10 (0 = the scenario's N)")
    if seed < -1:
        raise ConfigError("seed", f"must be >= 0 or -1, got {seed}", "pass seed:=0 (-1 = the scenario's seed)")
    scenario = load_scenario(name, n_agents=n_agents or None, seed=None if seed == -1 else seed,
                             overrides=overrides, check_path=False)
    check_ros_supported(scenario.params)  # a baseline strategy is refused, not run as the proposed one
    check_ros_timing(scenario.params)
    return scenario


def check_positive(field: str, value: float, fix: str) -> float:
    """Return ``value`` or raise ConfigError when it is not a positive finite number."""
    if not (value == value and 0.0 < value < float("inf")):
        raise ConfigError(field, f"must be a positive number, got {value}", fix)
    return float(value)


class StopRequest:
    """SIGINT / SIGTERM as a request to stop, read by the node's spin loop: never an exception.

    rclpy's own handlers (``rclpy.init`` default) shut the context down from the signal and chain
    to Python's, which raises ``KeyboardInterrupt`` at whatever bytecode the main thread is on: in
    the middle of a callback, e.g. half-way through writing a bag record (the record is torn and
    the bag unreadable), or publishing on a context that is already invalid ("Exception in
    'subscriptions' callback"). A node built with :func:`init_ros` instead lets its callbacks
    finish, sees :attr:`requested` in its loop (within one ``spin_once`` timeout), then cleans up
    and shuts down itself.

    :func:`install` also registers ``faulthandler`` on SIGUSR1: ``kill -USR1 <pid>`` writes every
    thread's Python stack to the node's stderr (its log), to see where a stalled node is.
    """

    def __init__(self) -> None:
        self.signum: int | None = None

    @property
    def requested(self) -> bool:
        """True once SIGINT or SIGTERM arrived."""
        return self.signum is not None

    def _handler(self, signum: int, _frame: Any) -> None:
        self.signum = signum

    def install(self) -> "StopRequest":
        """Install the handlers (main thread only); returns self."""
        signal.signal(signal.SIGINT, self._handler)
        signal.signal(signal.SIGTERM, self._handler)
        if hasattr(signal, "SIGUSR1"):
            faulthandler.register(signal.SIGUSR1, all_threads=True)
        return self


def init_ros(args: list[str] | None = None) -> StopRequest:
    """``rclpy.init`` without rclpy's signal handlers, then :class:`StopRequest` handlers installed.

    Raises rclpy's ``RCLError`` for bad ``--ros-args`` like ``rclpy.init``. With
    ``SWARM_DDS_WARNINGS=1`` (the launcher sets it) Fast DDS's own warnings go to the node's output
    first (:mod:`swarm_ros.dds_log`), so a port it resets or removes is on record. It first
    takes the machine's start-up gate (:mod:`swarm_ros.startup_gate`); the caller calls
    ``startup_gate.release()`` once its nodes exist (``run_node_main`` does).
    """
    why_not = dds_log.enable_from_env()
    if why_not:
        print(why_not, file=sys.stderr)
    note = startup_gate.acquire()
    if note:
        print(note, file=sys.stderr)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except BaseException:
        startup_gate.release()
        raise
    return StopRequest().install()


#: Wall s the ROS teardown of a node process (executor, nodes, DDS participant) may take before the process exits
#: without it (:class:`TeardownWatchdog`); the launcher escalates to SIGTERM only after its own SIGINT timeout.
TEARDOWN_TIMEOUT_S = 10.0


def run_node_main(prog: str, build: Callable[[], Sequence[Node]], args: list[str] | None = None,
                  done: Callable[[Node], bool] | None = None, teardown_timeout_s: float = TEARDOWN_TIMEOUT_S) -> int:
    """Jazzy-style main: init, build the node(s), spin until shutdown, always ``try_shutdown``.

    ``build`` returns the nodes to spin (one, or several for agent groups). A ConfigError or a
    parameter type error prints ``<prog>: <message>`` and returns 2; a node may request a different
    exit code by setting ``node.exit_code`` and calling ``rclpy.try_shutdown()``. ``done(first node)``,
    if given, ends the spin too (a node whose work has a natural end: the recorder, the monitor). On every
    way out (a stop signal, Ctrl-C, an error) each node's ``close_outputs()`` (if it has one: the files it
    writes, a bag, its network counts) runs first, then the ROS teardown (:func:`teardown_ros`) under a
    :class:`TeardownWatchdog` of ``teardown_timeout_s``.
    """
    try:
        stop = init_ros(args)
    except RCLError as exc:
        print(f"{prog}: bad ROS arguments: {_one_line(exc)}. Fix: check the --ros-args syntax; quote YAML strings, "
              f"e.g. -p overrides:='\"{{v_max: 1.0}}\"'", file=sys.stderr)
        return EXIT_CONFIG
    nodes: list[Node] = []
    executor: rclpy.executors.Executor | None = None
    code = 0
    try:
        try:
            nodes = list(build())
        finally:
            startup_gate.release()  # the participant and its ports exist (or building failed)
        executor = make_executor(nodes[0])
        for n in nodes:
            executor.add_node(n)
        # spin_once in a loop (not spin()): the loop ends on a stop request (SIGINT/SIGTERM, see
        # StopRequest) or when a node shuts the context down itself (mission over)
        while nodes[0].context.ok() and not stop.requested and not (done is not None and done(nodes[0])):
            executor.spin_once(timeout_sec=0.1)
    except (ConfigError, ParameterException) as exc:
        print(f"{prog}: {_one_line(exc)}", file=sys.stderr)
        code = EXIT_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if rclpy.ok():
            raise
        # the context was shut down while the nodes were being built: a normal shutdown
    finally:
        for n in nodes:
            code = code or int(getattr(n, "exit_code", 0))
            close = getattr(n, "close_outputs", None)
            if close is not None:
                close()
        teardown_ros(prog, code, executor, nodes, teardown_timeout_s)
    return code


def teardown_ros(prog: str, code: int, executor: rclpy.executors.Executor | None, nodes: Sequence[Node],
                 timeout_s: float = TEARDOWN_TIMEOUT_S) -> None:
    """A node process's ROS teardown, in rclpy's order and under a :class:`TeardownWatchdog` (``code``: the exit
    code it keeps if the bound ends the process); call it once the process's files are written.

    1. The executor is shut down: the events executor holds every entity it serves "in use" until then, so a node
       destroyed before only marks them for destruction, and they were really destroyed when the executor object
       was freed, after ``rclpy.try_shutdown``, on the way out of ``main`` (the stack of a node hung at SIGINT ended
       in ``rclpy/event_handler.py`` ``__exit__`` under ``main``). This order alone did not end the hang.
    2. The nodes are destroyed, then ``rclpy.try_shutdown()``.
    3. The context is destroyed (``Context.destroy``): its DDS participant is deleted now, its threads stopped,
       instead of at the interpreter's exit."""
    context = nodes[0].context if nodes else None
    with TeardownWatchdog(prog, code, timeout_s):
        if executor is not None:
            executor.shutdown()
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
        if context is not None:
            context.destroy()


class TeardownWatchdog:
    """A bound on a node process's ROS teardown: past ``timeout_s`` wall s, one line on stderr and ``os._exit(code)``.

    The teardown can hang inside the middleware when many processes stop at once. test_ros_central's SIGINT test
    (central + 10 agent processes, SIGINT to all together) was run 60 + 47 times on 2026-12-22 (one core busy for
    about half of them): 4 of 60, then 2 of 47, had one agent that never got out of destroying an rcl entity (its
    node, a service, an event handler, a raw reader; py-spy ``--native``: the main thread spinning in
    ``clock_gettime`` with the GIL held), and before this bound only SIGKILL ended it (the CI failure of 5e29aea).
    Everything the process owes is written before the teardown (a node's ``close_outputs``, world_sim's bag), so
    exiting then loses nothing; the peers see the participant go at its lease's end. A context manager around the
    teardown. When the hang holds the GIL the timer cannot run: faulthandler's watchdog ends the process
    :attr:`HARD_MARGIN_S` later instead (exit 1, ``Timeout (...)!`` and every thread's stack on stderr).
    """

    HARD_MARGIN_S = 5.0

    def __init__(self, prog: str, code: int, timeout_s: float) -> None:
        self.prog, self.code, self.timeout_s = prog, int(code), float(timeout_s)
        self._timer = threading.Timer(self.timeout_s, self._expire)
        self._timer.daemon = True

    def __enter__(self) -> "TeardownWatchdog":
        self._timer.start()
        # the hard bound, HARD_MARGIN_S later: faulthandler's own C thread, which needs no GIL. A hang in native code
        # may hold it (py-spy --native: the main thread spinning in clock_gettime under rcl's node destruction,
        # "active+gil"), and then the timer above never runs. It writes "Timeout (...)!" and every thread's stack,
        # then exits with 1.
        faulthandler.dump_traceback_later(self.timeout_s + self.HARD_MARGIN_S, exit=True)
        return self

    def __exit__(self, *_exc: object) -> None:
        self._timer.cancel()
        faulthandler.cancel_dump_traceback_later()

    def _expire(self) -> None:
        print(f"{self.prog}: the ROS teardown (executor, nodes, DDS participant) did not end within "
              f"{self.timeout_s:g} s; exiting without it, code {self.code} (its outputs were written before)",
              file=sys.stderr, flush=True)
        os._exit(self.code)


EXECUTORS = ("events", "single_threaded")


def make_executor(node: Node) -> rclpy.executors.Executor:
    """The executor named by ``node``'s ``executor`` parameter (declared here); see :func:`executor_of`."""
    choice = node.declare_parameter("executor", "events").value
    if choice not in EXECUTORS:
        raise ConfigError("executor", f"unknown executor '{choice}'", f"use one of: {', '.join(EXECUTORS)}")
    return executor_of(choice, node)


def executor_of(kind: str, node: Node) -> rclpy.executors.Executor:
    """Executor ``kind`` (one of :data:`EXECUTORS`) in ``node``'s context.

    ``events``: rclpy's C++ events executor (``rclpy.experimental.EventsExecutor``), about twice as
    fast per callback as the Python one, which matters in lockstep; an rclpy without it (a stock
    install before the backport) gets the classic one with a warning. ``single_threaded``: the
    classic ``SingleThreadedExecutor``, the fallback if the experimental one misbehaves.
    """
    if kind == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            node.get_logger().warning("rclpy.experimental.EventsExecutor is not available; using single_threaded")
        else:
            return EventsExecutor(context=node.context)
    return rclpy.executors.SingleThreadedExecutor(context=node.context)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    if isinstance(exc, RCLError):
        return text.split(", at /")[0]
    if isinstance(exc, ParameterException) and "Fix:" not in text:
        text += ". Fix: pass a value of the declared type (see README, 'ROS interface')"
    return text
