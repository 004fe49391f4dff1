from setuptools import find_packages, setup

package_name = 'master_bridge_node'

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
    description='Bounded operator force on the informed slave.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'master_bridge = master_bridge_node.master_bridge:main',
            'teleop_keyboard = master_bridge_node.teleop_keyboard:main',
        ],
    },
)
