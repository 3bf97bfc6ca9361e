"""ament_python build of swarm_agent (agent_node, agent_group, the master role)."""

from setuptools import find_packages, setup

package_name = "swarm_agent"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="swarm-transport maintainers",
    maintainer_email="maintainers@swarm-transport.dev",
    description="One robot of the unit-load transport swarm (Eq. 1, Phase 2 goal update, master role).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "agent_node = swarm_agent.agent_node:main",
            "agent_group = swarm_agent.agent_group:main",
        ],
    },
)
