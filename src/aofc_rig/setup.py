from glob import glob

from setuptools import find_packages, setup

package_name = 'aofc_rig'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='AOFC rig developers',
    maintainer_email='rig@example.com',
    description='The emulated rig as a ROS 2 graph: graph runs, operator verbs, bench, and the rig command.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'rig = aofc_rig.cli.main:main',
            'rig_container = aofc_rig.graph.container:main',
        ],
    },
)
