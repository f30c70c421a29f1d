from setuptools import find_packages, setup

package_name = 'wind_ingest'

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
    maintainer='Interval trajectories team',
    maintainer_email='dev@interval-trajectories.org',
    description='Ensemble wind forecasts in: model, NetCDF reader, synthetic ensemble.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'wind_ingest_node = wind_ingest.node:main',
        ],
    },
)
