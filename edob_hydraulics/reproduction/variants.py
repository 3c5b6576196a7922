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

"""
The runs of the matrix that are not a controller with its defaults: tuned gains.

On the rig the Fig. 22 case runs ARC and OBCC with the gains tuned there (TUNED_GAINS:
params/tuned/rig.yaml, written by tools/tune_rig.py), and EDOBNC a second time as a
variant (VARIANTS): with the gains the same procedure gives it (params/tuned/rig_edobnc.yaml),
beside the paper's gains that the claims judge. A run is named by its label: a controller
of the table, or a variant's name. ``label`` is its readable name in figures and REPORT.md.
"""

import dataclasses

from edob_hydraulics.core import config, laws


@dataclasses.dataclass(frozen=True)
class Variant:
    """A controller run with tuned gains under a name of its own."""

    controller: str
    tuned: str     # params/tuned/<tuned>.yaml
    label: str


VARIANTS = {'edobnc_tuned': Variant('edobnc', 'rig_edobnc', 'EDOBNC tuned')}
# (plant profile, controller) -> params/tuned/<name>.yaml its runs on that plant apply.
TUNED_GAINS = {('rig', 'arc'): 'rig', ('rig', 'obcc'): 'rig'}


def controller_of(name):
    """Return the controller that the run label ``name`` runs."""
    return VARIANTS[name].controller if name in VARIANTS else name


def tuned_of(plant, name):
    """Return the tuned-gains name a run ``name`` on ``plant`` applies, or None."""
    if name in VARIANTS:
        return VARIANTS[name].tuned
    return TUNED_GAINS.get((plant, name))


def label(name):
    """Return the readable name of the run label ``name`` (a controller's, or a variant's)."""
    return VARIANTS[name].label if name in VARIANTS else laws.label(name)


def values_for(values, plant, name):
    """
    Return ``values`` with the tuned gains of the run ``name`` on ``plant`` applied.

    Raises
    ------
    ParameterError
        The tuned-gains file is missing or invalid (run tools/tune_rig.py).

    """
    tuned = tuned_of(plant, name)
    if tuned is None:
        return values
    result = dict(values)
    result.update(config.parse_params_file(config.tuned_file(tuned)))
    config.check_consistency(result)
    return result
