# Copyright 2026 edob_hydraulics maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Install edob_hydraulics: with colcon (ament_python) or with pip into a venv."""

from glob import glob
import os
import runpy

from setuptools import find_packages, setup

PACKAGE = 'edob_hydraulics'
HERE = os.path.dirname(os.path.abspath(__file__))
# The controller table and the commands, read without importing the package (it may not be
# installed yet). Every command starts under console.py's Ctrl-C guard.
TABLE = runpy.run_path(os.path.join(HERE, PACKAGE, 'core', 'laws', 'table.py'))
CONSOLE = runpy.run_path(os.path.join(HERE, PACKAGE, 'console.py'))
COMMANDS = [*CONSOLE['NODES'], *CONSOLE['TOOLS']]
SCRIPTS = ([CONSOLE['entry_point'](command) for command in COMMANDS]
           + [CONSOLE['entry_point'](node, controller=True) for node in TABLE['nodes']()])

setup(
    name=PACKAGE,
    version='0.4.0',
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
                      'tqdm', 'mcap', 'jsonschema>=4.10'],   # 4.10.3: Debian 12's, tested
    # Optional features, each with one line saying how to install it where it is missing:
    # a sweep's runs.parquet; a study on a Dask cluster (--scheduler); a search: section.
    extras_require={'parquet': ['pyarrow'], 'cluster': ['dask', 'distributed'],
                    'tuning': ['optuna']},
    zip_safe=False,
    maintainer='edob_hydraulics maintainers',
    maintainer_email='maintainers@edob-hydraulics.example.org',
    description='EDOB-based cascade control of an electro-hydraulic single-rod cylinder',
    license='Apache-2.0',
    entry_points={
        'console_scripts': SCRIPTS,
    },
)
