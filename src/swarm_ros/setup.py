"""ament_python build of swarm_ros (the ROS glue shared by every node; no executables)."""

from setuptools import find_packages, setup

package_name = "swarm_ros"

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
    description="ROS glue shared by the transport swarm's nodes: conversions, QoS, topics, node set-up, CDR.",
    license="Apache-2.0",
)
