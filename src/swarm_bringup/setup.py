from glob import glob

from setuptools import find_packages, setup

package_name = 'swarm_bringup'
# The repository's config/ (scenarios, node parameters) is installed with this package, so
# `ros2 run ... -p scenario_file:=default.yaml` works from any directory.
CONFIG = '../../config'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config/scenarios',
         sorted(glob(CONFIG + '/scenarios/*.yaml'))),
        ('share/' + package_name + '/config/params', sorted(glob(CONFIG + '/params/*.yaml'))),
        ('share/' + package_name + '/config/dds', sorted(glob(CONFIG + '/dds/*.xml'))),
        ('share/' + package_name + '/config/foxglove',
         sorted(glob(CONFIG + '/foxglove/*.json'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Swarm teleoperation maintainers',
    maintainer_email='swarm-teleop@example.org',
    description='Experiment runner: processes, MCAP, metrics, plots.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'experiment = swarm_bringup.experiment:main',
            'replot = swarm_bringup.replot:main',
            'live_view = swarm_bringup.live_view:main',
            'compare = swarm_bringup.compare:main',
        ],
    },
)
