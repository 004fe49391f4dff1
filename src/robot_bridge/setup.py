from setuptools import find_packages, setup

package_name = 'robot_bridge'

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
    description='Robot bridge: poses in, the slave state out; the law force to cmd_vel.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'robot_bridge = robot_bridge.bridge:main',
        ],
    },
)
