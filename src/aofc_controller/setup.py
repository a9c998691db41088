from glob import glob

from setuptools import find_packages, setup

package_name = 'aofc_controller'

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
    description=('Augmented adaptive output-feedback controller: lead compensator, RIC, NN'
                 ' adaptive element with error observer, control hedging.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'aofc_node = aofc_controller.aofc_node:main',
        ],
        'rig.controllers': [
            'aofc = aofc_controller.hosted:Aofc',
            'dob = aofc_controller.hosted:Dob',
        ],
    },
)
