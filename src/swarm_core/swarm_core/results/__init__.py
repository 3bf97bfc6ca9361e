"""Recording and results: what a run leaves behind and what is read back from it (ROS-free).

Layered bottom-up, each module importing only those below it (and ``swarm_core.errors``):

* :mod:`swarm_core.results.bagio`: rosbag2 / MCAP writer (the recorder's) and readers, bag
  recovery after a hard kill; CLI ``python -m swarm_core.results.bagio info|recover <bag>``;
* :mod:`swarm_core.results.bagcheck`: is a recorded bag whole and readable (counts, decoding,
  start-up); CLI ``python -m swarm_core.results.bagcheck <bag> ...`` (mcap, rosbags, pyyaml only);
* :mod:`swarm_core.results.report_data`: a bag's messages as numpy series (:class:`RunData`);
* :mod:`swarm_core.results.run_summary`: the mission summary of a recorded run (``summary.json``
  of the launcher, the report's "from the bag" column).

Nothing in the paper's modules (``swarm_core.*`` outside this package) imports from here.
"""
