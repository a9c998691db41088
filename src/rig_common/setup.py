from glob import glob

from setuptools import find_packages, setup

package_name = 'rig_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['fastdds.xml', 'fastdds_localhost.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='AOFC rig developers',
    maintainer_email='rig@example.com',
    description=('ROS 2 glue shared by the rig nodes: topic table, QoS, parameter declaration'
                 ' from the core dataclasses, node entry points.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [

        ],
    },
)
