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
Plant identification from recorded bags: ``edob-sim identify BAG... --out DIR``.

Pure numerics (numpy), no rclpy: recordings (reading and refusing bags), numerics (the
zero-phase Savitzky-Golay differentiator, the exact recursions, least squares and
instrumental variables with Newey-West errors, golden section), hydraulic_fit (valve and
eqs. 2-6), load_fit (eq. 1's load, Bouc-Wen or Maxwell), identify (the whole, with its
validation), profile_yaml (profile.yaml), report (replay, REPORT.md, figures), excitation (a
multisine reference), cli (the subcommand's logic), errors.
"""
