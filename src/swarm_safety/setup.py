from setuptools import find_packages, setup

package_name = 'swarm_safety'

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
    description='One latched e-stop for the swarm, raised by watchdogs.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'safety_watchdog = swarm_safety.safety_watchdog:main',
        ],
    },
)
