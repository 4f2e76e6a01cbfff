"""Build script for flexgust_ros (ament_python; also a plain pip package)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'flexgust_ros'

data_files = [
    # Marker that makes the package visible in the ament index (ros2 run / ros2 pkg).
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
    ('share/' + PACKAGE, ['package.xml']),
]
# The aircraft and node YAML files: flexgust_ros.config.config_dir() finds them in config/ of a
# checkout or an editable install, else in share/flexgust_ros/config under the install prefix.
config_files = sorted(glob('config/*.yaml'))
if config_files:
    data_files.append(('share/' + PACKAGE + '/config', config_files))
# the example campaign files (docs/campaigns.md)
campaign_files = sorted(glob('config/campaigns/*.yaml'))
if campaign_files:
    data_files.append(('share/' + PACKAGE + '/config/campaigns', campaign_files))

setup(
    name=PACKAGE,
    version='0.1.0',
    description='Gust response of a very flexible flying wing (Patil & Taylor, AIAA 2006-1638) with ROS 2 nodes',
    license='Apache-2.0',
    python_requires='>=3.12',
    packages=find_packages(exclude=['tests', 'tests.*']),
    include_package_data=True,
    data_files=data_files,
    zip_safe=True,
    install_requires=[
        'numpy',
        'scipy',
        'pyyaml',
        'rerun-sdk==0.41.0',
        # result files (flexgust simulate --out): Arrow IPC streams; rerun-sdk needs pyarrow >= 18 too
        'pyarrow>=18',
        'numba',
        'dask[distributed]',
        # rosbag2 bags of the node (bag.path): the MCAP container, and the CDR length of a message
        'mcap==1.6.0',
        'mcap-ros2-support==0.6.0',
    ],
    # Not tests_require: current setuptools ignores it, and `colcon test` then runs 0 tests.
    extras_require={
        # rosbags reads the node's bags back in the tests, as a reader independent of the writer;
        # pytest-xdist: `make test` runs on two workers (README, docs/development.md#parallel-tests)
        'test': ['pytest', 'pytest-xdist', 'matplotlib', 'rosbags==0.11.9'],
        'figures': ['matplotlib'],
    },
    entry_points={
        'console_scripts': [
            'flexgust = flexgust_ros.cli:main',
            'flexgust_node = flexgust_ros.ros.node:main',
            'flexgust_gla_controller = flexgust_ros.ros.gla_controller:main',
        ],
    },
)
