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
Faults of the running realtime loop, as processes: the valve ends safe, a restart resyncs.

Each case starts the loop (bag_recorder, edob_observer, cascade_controller, plant_sim) as
separate processes in realtime, each in its own process group, on a leased ROS_DOMAIN_ID with
localhost discovery, injects one fault of
``edob_hydraulics.fault_drill`` and reads the nodes' logs. It asserts what happens, never
how fast: docs/SAFETY.md quotes the times that ``tools/fault_drill.py`` prints.
"""

from edob_hydraulics import fault_drill, node_runs
import pytest


def fault(name):
    """Return the Fault called ``name``."""
    return next(fault for fault in fault_drill.FAULTS if fault.name == name)


@pytest.mark.ros
def test_a_killed_controller_leaves_the_valve_closed(tmp_path, ros_domain):
    outcome = fault_drill.drill(fault('kill controller'), str(tmp_path),
                                node_runs.environment(ros_domain))
    assert outcome.seconds is not None, 'plant_sim never said the valve is safe'
    lines = fault_drill.log_lines(str(tmp_path / 'logs' / 'plant_sim.log'))
    assert any(severity == 'WARN' and fault_drill.VALVE_SAFE in message
               for _, severity, _, message in lines)


@pytest.mark.ros
def test_a_restarted_plant_is_picked_up_from_sample_0(tmp_path, ros_domain):
    outcome = fault_drill.drill(fault('restart plant'), str(tmp_path),
                                node_runs.environment(ros_domain))
    assert outcome.seconds is not None, 'the controller never commanded zero'
    assert outcome.resumed_seconds is not None, 'the loop never started over'
    for node in ('edob_observer', 'cascade_controller'):
        lines = fault_drill.log_lines(str(tmp_path / 'logs' / f'{node}.log'))
        assert any(fault_drill.RESTARTED in message for _, _, _, message in lines), node


def test_log_lines_are_parsed_with_their_stamps(tmp_path):
    path = tmp_path / 'node.log'
    path.write_text('[INFO] [1797204823.581725488] [plant_sim]: lockstep: waiting\n'
                    'a line of something else\n'
                    '[WARN] [1797204824.5] [cascade_controller]: no measurement: zero\n')
    assert fault_drill.log_lines(str(path)) == [
        (1797204823.581725488, 'INFO', 'plant_sim', 'lockstep: waiting'),
        (1797204824.5, 'WARN', 'cascade_controller', 'no measurement: zero')]
    assert fault_drill.log_lines(str(tmp_path / 'missing.log')) == []
