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
The figures of merit of a recording, and the comparison of several.

The metrics are those of :func:`edob_hydraulics.core.metrics.summary` on the aligned RunData,
the same as the offline simulator's, computed the same way; a recording adds what only it
has: the bag's metadata, the topics its measurement came from (the measurement topic, or
the older joint states and chamber pressures), the settings and where each came from (the
driving force's too), the sample report (missing samples, rejected messages), the real-time
deadline misses and the notes; for a bag its recorder never closed (killed), what was
recovered and what is missing at its end (``recovered``; None for a closed bag).
"""

import dataclasses

from edob_hydraulics.bag import contract as topic_contract
from edob_hydraulics.bag.reader import read_bag
from edob_hydraulics.core import metrics
from edob_hydraulics.evaluation import settings as run_settings
from edob_hydraulics.evaluation.align import align, measurement_topics, valve_topic
import numpy as np

COMPARISON_KEYS = (('samples', 'duration_s') + metrics.ERROR_METRICS
                   + ('valve_saturated_fraction', 'min_pressure_pa', 'max_pressure_pa'))
ESTIMATE_KEYS = ('final_estimates', 'estimate_ranges', 'estimates_bounded')
# The pressure signals whose ranges metrics.json gives (Ps only where the bag measures it).
PRESSURES = ('piston_pressure', 'rod_pressure', 'supply_pressure')


@dataclasses.dataclass
class Evaluation:
    """
    Everything the outputs of one bag are made of.

    Attributes
    ----------
    recording : Recording
        The decoded bag.
    run : RunData
        The aligned samples, named as a simulation's.
    metrics : dict
        metrics.json's content, JSON-ready (NaN as None).

    """

    recording: object
    run: object
    metrics: dict


def evaluate(recording, options=None):
    """
    Return the :class:`Evaluation` of a recording: aligned samples and metrics.json content.

    Parameters
    ----------
    recording : Recording
        A decoded bag (``bag.read_bag``).
    options : Options, optional
        Flags and params-file defaults; the package's params file by default.

    Raises
    ------
    BagError
        No sample stamp is common to the required topics.
    CustomDataError, EvaluationError
        A bad custom_data value; a params file whose law estimates cannot be built.

    """
    options = options or run_settings.default_options()
    settings = run_settings.resolve_settings(recording, options)
    run, report = align(recording, options, settings)
    notes = list(recording.notes) + run_settings.custom_notes(recording) + report.pop('notes')
    info = run.info
    result = {
        'bag': info.source,
        'storage': recording.storage,
        'metadata_version': recording.metadata_version,
        'ros_distro': recording.ros_distro,
        'label': info.label,
        'label_source': settings['label']['source'],
        'scenario': info.scenario,
        'controller_law': recording.law,
        'settings': settings,
        'measurement_topics': [topic.name for topic in measurement_topics(recording)],
        'valve_command_topic': valve_topic(recording)[0].name,
        'start_stamp_ns': int(run['stamp'][0]),
        'recovered': recording.recovery,
    }
    result.update(metrics.summary(run))
    result['steady_state'] = 'last complete cycle' if result['per_cycle'] else \
        'whole run (no period, or no complete cycle)'
    result['pressure_ranges_pa'] = {name: [float(np.min(run[name])), float(np.max(run[name]))]
                                    for name in PRESSURES if name in run}
    skipped = {}
    if not info.estimates:
        skipped['estimates'] = settings['estimates']['source']
        result.update(dict.fromkeys(ESTIMATE_KEYS))
    if 'load_force' not in recording.topics:
        skipped['true_load_force'] = f'no {recording.contract.topics["load_force"]} in the ' \
                                     'bag (simulation only)'
    result['sample_report'] = report
    result['realtime'] = _realtime(recording)
    if not result['realtime']['recorded']:
        skipped['deadline_misses'] = result['realtime']['reason']
    result['skipped'] = skipped
    result['notes'] = notes
    return Evaluation(recording, run, metrics.json_ready(result))


def evaluate_bag(path, options=None):
    """Return the :class:`Evaluation` of the bag at ``path`` (read_bag, then evaluate)."""
    options = options or run_settings.default_options()
    return evaluate(read_bag(path, options.contract), options)


def _realtime(recording):
    if recording.diagnostics is None:
        return {'recorded': False,
                'reason': f'no {topic_contract.REALTIME_STATUS!r} status on '
                          f'{topic_contract.DIAGNOSTICS_TOPIC} (lockstep run, or not recorded)'}
    figures = {key: recording.diagnostics.get(key) for key in topic_contract.REALTIME_KEYS}
    figures['recorded'] = True
    figures['source'] = (f'last {topic_contract.REALTIME_STATUS!r} status on '
                         f'{topic_contract.DIAGNOSTICS_TOPIC}')
    return figures


def comparison(bag_metrics, names):
    """
    Return comparison.json from each bag's metrics.json content, in the order given.

    Parameters
    ----------
    bag_metrics : sequence of dict
        ``Evaluation.metrics`` of each bag.
    names : sequence of str
        The output directory of each bag.

    """
    bags = []
    for found, name in zip(bag_metrics, names):
        entry = {'label': found['label'], 'bag': found['bag'], 'directory': name,
                 'controller': found['controller'], 'controller_law': found['controller_law'],
                 'scenario': found['scenario']}
        entry.update({key: found[key] for key in COMPARISON_KEYS})
        entry['per_cycle_rms_error_m'] = [cycle['rms_error_m'] for cycle in found['per_cycle']]
        entry['missing_samples'] = found['sample_report']['missing_samples']
        entry['deadline_misses'] = found['realtime'].get('deadline_misses')
        entry['recovered'] = found.get('recovered')
        bags.append(entry)
    best = {}
    for key in ('rms_error_m', 'last_cycle_rms_error_m', 'max_abs_error_m'):
        candidates = [entry for entry in bags if entry[key] is not None]
        if candidates:
            best[key] = min(candidates, key=lambda entry: entry[key])['label']
    return metrics.json_ready({'bags': bags, 'lowest': best})
