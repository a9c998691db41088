from setuptools import find_packages, setup

package_name = 'aofc_experiments'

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
    maintainer='AOFC rig developers',
    maintainer_email='rig@example.com',
    description="Section V's experiments without ROS: scenarios, closed loop, metrics, study, sweep, figures.",
    license='Apache-2.0',
)
