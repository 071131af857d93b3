from setuptools import find_packages, setup

package_name = 'sea_vsic_ros'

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
    maintainer='sea_vsic developers',
    maintainer_email='sea-vsic@example.org',
    description='VSIC controller, virtual-environment reference generator, EtherCAT bridge, and the ROS-free numerical core (filters, controllers, passivity analysis) for a series elastic actuator.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        # Entry points are added by the issues that build the nodes.
        'console_scripts': [
            'vsic_controller = sea_vsic_ros.nodes.vsic_controller:main',
            'reference_generator = sea_vsic_ros.nodes.reference_generator:main',
            'bringup = sea_vsic_ros.bringup:main',
            'sea-passivity = sea_vsic_ros.analysis.cli:main',
            'ethercat_bridge = sea_vsic_ros.nodes.ethercat_bridge:main',
            'sea_suite = sea_vsic_ros.nodes.composed:main',
        ],
    },
)
