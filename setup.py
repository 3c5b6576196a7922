"""Install edob_hydraulics: with colcon (ament_python) or with pip into a venv."""

from glob import glob
import os
import runpy

from setuptools import find_packages, setup

PACKAGE = 'edob_hydraulics'
HERE = os.path.dirname(os.path.abspath(__file__))
# The controller table, read without importing the package (it may not be installed yet).
TABLE = runpy.run_path(os.path.join(HERE, PACKAGE, 'core', 'laws', 'table.py'))

NODES = {
    'plant_sim': 'edob_hydraulics.nodes.plant_sim:main',
    'edob_observer': 'edob_hydraulics.nodes.edob_observer:main',
    'bag_recorder': 'edob_hydraulics.nodes.bag_recorder:main',
    'edob_container': 'edob_hydraulics.nodes.container:main',
    'hardware_bridge': 'edob_hydraulics.nodes.hardware_bridge:main',
}
NODES.update({node: f'edob_hydraulics.nodes.controller:main_{node}'
              for node in TABLE['nodes']()})
TOOLS = {
    'edob-sim': 'edob_hydraulics.cli.sim:main',
    'edob-evaluate': 'edob_hydraulics.cli.evaluate:main',
    'edob-run': 'edob_hydraulics.cli.run:main',
    'bench_emulator': 'edob_hydraulics.cli.bench_emulator:main',
}

setup(
    name=PACKAGE,
    version='0.2.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/params', sorted(glob('params/*.yaml'))),
        ('share/' + PACKAGE + '/params/profiles', sorted(glob('params/profiles/*.yaml'))),
        ('share/' + PACKAGE + '/params/studies', sorted(glob('params/studies/*.yaml'))),
        ('share/' + PACKAGE + '/params/tuned', sorted(glob('params/tuned/*.yaml'))),
        ('share/' + PACKAGE + '/launch', sorted(glob('launch/*.launch.py'))),
    ],
    install_requires=['setuptools', 'numpy', 'numba', 'pyyaml', 'matplotlib', 'rosbags',
                      'tqdm', 'dask', 'distributed'],
    zip_safe=False,
    maintainer='edob_hydraulics maintainers',
    maintainer_email='maintainers@edob-hydraulics.example.org',
    description='EDOB-based cascade control of an electro-hydraulic single-rod cylinder',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in {**NODES, **TOOLS}.items()],
    },
)
