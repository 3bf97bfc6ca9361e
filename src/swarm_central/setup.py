"""ament_python build of swarm_central (central_node)."""

from setuptools import find_packages, setup

package_name = "swarm_central"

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
    description="Phase 1 central controller of the unit-load transport swarm.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "central_node = swarm_central.central_node:main",
        ],
    },
)
