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
The identified plant as a plant profile: ``profile.yaml`` in the format of params/profiles/.

An overlay of params/edob_hydraulics.yaml that ``edob-sim run --profile PATH``, ``sweep`` and
``reproduce`` take (config.profile_file accepts a path to a .yaml file) and that passes the
strict key check (config.parse_params_file). Like rig.yaml it leaves the controllers'
nominal model (cylinder.*, hydraulics.*, valve.*) alone and sets the true plant apart from
it: ``mismatch.bulk_modulus_factor`` (identified beta_e / nominal), ``mismatch.flow_gain_factor``
(the two chambers' identified kq kx over the nominal, their mean: the profile has one
factor for both; each is in identification.json), ``mismatch.leakage_coefficient``
(identified Ct above the nominal; 0 where not identified). The load goes into the set of
the recorded solenoid state (``load.solenoid_on_values`` or ``_off_values``), the valve's
dynamics and delay into ``valve_dynamics.*`` and ``computation_delay_samples``, the measured
noise into ``sensors.*``. Each value carries its standard error and source as a comment.

The valve's null bias and deadband have no parameter in the plant (plant_sim's valve has
neither): they are reported in identification.json and REPORT.md and as comments here;
set ``valve.safe_command`` of hardware_bridge to the null bias.
"""

import math

from edob_hydraulics.identification import hydraulic_fit, load_fit

PROFILE_FILE = 'profile.yaml'
NOISE_FLOOR = {'position': 1.0e-7, 'pressure': 100.0}   # [m, Pa] below: no noise


def _number(value):
    """Return ``value`` as the params files write a double (always with a point)."""
    text = repr(float(value))
    return text if ('.' in text or 'e' in text or 'inf' in text or 'nan' in text) \
        else text + '.0'


def _error_text(value, error, unit):
    if not math.isfinite(error):
        return 'standard error: not resolved'
    relative = f', {100.0 * error / abs(value):.2g} %' if value else ''
    return f'+- {error:.3g} {unit}{relative}'.replace('  ', ' ')


def load_overrides(fitted, solenoid):
    """Return ``{parameter: value}`` of the load of ``fitted`` (a LoadFit) for the profile."""
    prefix = 'load.solenoid_on_values.' if solenoid else 'load.solenoid_off_values.'
    values = fitted.values
    found = {'load.hysteresis_model': fitted.model,
             prefix + 'damping_extend': max(values['damping_extend'], 0.0),
             prefix + 'damping_retract': max(values['damping_retract'], 0.0),
             'load.coulomb_friction': max(values['coulomb_friction'], 0.0),
             'load.friction_velocity_band': values['friction_velocity_band']}
    if fitted.model == load_fit.BOUC_WEN:
        found[prefix + 'hysteresis_force'] = max(values['hysteresis_force'], 0.0)
        found['load.hysteresis_length'] = values['hysteresis_length']
    else:
        found['load.maxwell_time_constant'] = values['maxwell_time_constant']
    return found


def profile_text(hydraulics, fitted, base, solenoid, noise, velocity):
    """
    Return ``(text, overrides)``: the profile's YAML with comments, and its values.

    ``base`` is the flat parameters of the known cylinder (the nominal model),
    ``noise`` ``{position, pressure}`` [m, Pa], ``velocity`` whether the recorded velocity
    is the position's backward difference.
    """
    h = hydraulics.values
    e = hydraulics.standard_errors
    plant_lines = []
    overrides = {}

    def put(name, value, comment):
        overrides[name] = value
        plant_lines.append((name, value, comment))

    bulk = h['bulk_modulus'] / base['hydraulics.bulk_modulus']
    bulk_error = _error_text(h['bulk_modulus'], e['bulk_modulus'], 'Pa')
    put('mismatch.bulk_modulus_factor', bulk,
        f'beta_e = {h["bulk_modulus"]:.4g} Pa {bulk_error}, nominal '
        f'{base["hydraulics.bulk_modulus"]:.4g} Pa; {hydraulic_fit.SOURCE}')
    factors = [h['flow_gain_piston'] / base['valve.flow_gain_piston'],
               h['flow_gain_rod'] / base['valve.flow_gain_rod']]
    put('mismatch.flow_gain_factor', sum(factors) / 2.0,
        f'mean of kq1 {h["flow_gain_piston"]:.4g} '
        f'{_error_text(h["flow_gain_piston"], e["flow_gain_piston"], "")} and kq2 '
        f'{h["flow_gain_rod"]:.4g} {_error_text(h["flow_gain_rod"], e["flow_gain_rod"], "")}'
        ' over nominal (one factor for both chambers)')
    leakage = h['leakage_coefficient'] - base['cylinder.leakage_coefficient']
    if hydraulics.identified['leakage_coefficient'] is True and leakage > 0.0:
        put('mismatch.leakage_coefficient', leakage,
            f'Ct = {h["leakage_coefficient"]:.3g} '
            f'{_error_text(h["leakage_coefficient"], e["leakage_coefficient"], "m^3/(s Pa)")}')
    else:
        put('mismatch.leakage_coefficient', 0.0,
            'leakage NOT IDENTIFIED: ' + str(hydraulics.identified['leakage_coefficient']
                                             if hydraulics.identified['leakage_coefficient']
                                             is not True else 'estimate not above nominal'))
    if h['natural_frequency'] > 0.0:
        put('valve_dynamics.enabled', True, "the pressures show the valve's dynamics")
        put('valve_dynamics.natural_frequency', h['natural_frequency'],
            f'{h["natural_frequency"] / (2 * math.pi):.4g} Hz '
            f'{_error_text(h["natural_frequency"], e["natural_frequency"], "rad/s")}')
        put('valve_dynamics.damping_ratio', hydraulic_fit.DAMPING_RATIO,
            'assumed, not fitted (hydraulic_fit.DAMPING_RATIO)')
    else:
        put('valve_dynamics.enabled', False,
            'valve bandwidth ' + str(hydraulics.identified['natural_frequency']))
    put('computation_delay_samples', int(h['computation_delay_samples']),
        'samples between the recorded command and the valve, by the least residual')
    for name, value in load_overrides(fitted, solenoid).items():
        key = name.split('.')[-1]
        error = fitted.standard_errors.get(key)
        comment = (f'{_error_text(value, error, load_fit.UNITS.get(key, ""))}; '
                   f'{load_fit.SOURCE}' if error is not None
                   else 'chosen by the held-out force-balance error')
        put(name, value, comment)
    noisy = noise['position'] > NOISE_FLOOR['position'] or \
        noise['pressure'] > NOISE_FLOOR['pressure']
    put('sensors.noise', bool(noisy), 'residual of a smooth fit to the recording')
    if noisy:
        put('sensors.position_noise_std', max(noise['position'], 1.0e-9),
            'std of the position about a cubic fit over 21 ms (includes quantisation)')
        put('sensors.pressure_noise_std', max(noise['pressure'], 1.0),
            'std of P1 about the same fit')
    put('sensors.velocity_from_difference', bool(velocity),
        'the recorded velocity is the backward difference of the position'
        if velocity else 'the recorded velocity is not the backward difference')
    found_deadband = 'found' if hydraulics.identified['deadband'] is True else 'none found'
    lines = ['# Plant profile identified from a recording by edob-sim identify',
             '# (edob_hydraulics.identification). An overlay of params/edob_hydraulics.yaml,',
             '# as params/profiles/*.yaml: use it with edob-sim run --profile PATH.',
             f'# Valve null bias {h["null_bias"]:.4g} V '
             f'{_error_text(h["null_bias"], e["null_bias"], "V")}, deadband half-width '
             f'{h["deadband"]:.3g} V ({found_deadband}): not parameters of the plant;',
             '# set hardware_bridge valve.safe_command to the null bias on the rig.',
             '', 'plant_sim:', '  ros__parameters:']
    for name, value, comment in plant_lines:
        if isinstance(value, bool):
            text = 'true' if value else 'false'
        elif isinstance(value, int):
            text = str(value)
        elif isinstance(value, str):
            text = value
        else:
            text = _number(value)
        lines.append(f'    {name}: {text}    # {comment}')
    return '\n'.join(lines) + '\n', overrides
