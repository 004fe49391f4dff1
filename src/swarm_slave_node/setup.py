from setuptools import find_packages, setup

package_name = 'swarm_slave_node'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Swarm teleoperation maintainers',
    maintainer_email='swarm-teleop@example.org',
    description='One slave process running the connectivity-preserving law.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'slave = swarm_slave_node.slave:main',
            'slave_group = swarm_slave_node.slave_group:main',
        ],
    },
)
