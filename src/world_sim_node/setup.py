from setuptools import find_packages, setup

package_name = 'world_sim_node'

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
    description='MuJoCo world simulator with range-gated pose relays.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'world_sim = world_sim_node.world_sim:main',
            'swarm_network = world_sim_node.swarm_network:main',
        ],
    },
)
