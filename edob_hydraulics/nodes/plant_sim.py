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
plant_sim: the simulated cylinder and load, with the topics a hardware bridge offers.

Publishes per sample k the measurement (x1, x2, P1, P2, Ps in one message: what the loop
reads), then, off the loop's path, /clock (lockstep), the rod's JointState for the standard
tools and the true load force (simulation only); subscribes to the valve command. The
sequencing is that of ``sequencing.plant``: in lockstep (the default) it computes sample
k+1 only once the command of sample k has come; in realtime it samples on the wall clock,
holds the newest command and sends the valve to 0 V when no fresh command came for
``command_timeout_samples`` sample times, or at once on a controller's watchdog command.

A state that is no longer finite (the integration failed) stops the plant: it says so in one
line on the log and /diagnostics and exits with code 1; nothing non-finite is published. A
valve command without the sample label (a plain ``ros2 topic pub``) answers no sample: it is
dropped and counted (``dropped valve_command: no_sample``), as any malformed one.

A callback that raises (they all run in the executor's thread: the sample timer, the
command subscription, the diagnostics) ends the plant clearly, as the non-finite state
does: the valve of the simulation at 0 V and no sample computed or published after the last
one sent, so no controller acts on a state that no longer advances; then an ERROR with the
cause and that sample on the log and /diagnostics, and exit code 1.
"""


from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from edob_hydraulics.core import actuator, plant
from edob_hydraulics.nodes import base, runner
from edob_hydraulics.sequencing import plant as sequencing
import msg_adapters
from msg_adapters import wire
import numpy as np
import rclpy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

NODE_NAME = 'plant_sim'


class PlantSim(base.EdobNode):
    """
    The core's simulated plant (plant.step, plant.measure) behind ROS topics.

    Publishes each sample's measurement, JointState and true load force, takes the valve
    command that answers it (lockstep: waits for it; realtime: every ``sample_time``, the
    valve at its safe value when it is late). README, "Nodes" and "Clock modes".
    """

    SCHEDULING_ROLE = 'critical'

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        params = self.snapshot
        self.state = plant.initial_state(params, self.value('initial_position'))
        self.sensor_state = plant.initial_sensor_state(self.state)
        self.measurement = np.empty(plant.MEASUREMENT_SIZE)
        # The previous command, for the one-sample computation delay (plant.hold_command).
        self.held_command = np.zeros(1)
        # Samples whose step clamped a pressure at Pt or Ps (plant.step).
        self.pressure_clamp_samples = 0
        self.warm_up()
        plant.seed_noise(self.value('sensors.noise_seed'))   # after the warm-up's draws
        self.last_sent = None
        self.valve_names = self.value('valve_names')
        self.command_wire = wire.ValveCommandWire(self.valve_names,
                                                  self.value('valve.max_command'))
        self.joint_name = self.value('joint_name')
        self.pub_measurement = self.data_publisher(Float64MultiArray,
                                                   self.value('topics.measurement'))
        self.pub_joint = self.data_publisher(JointState, self.value('topics.joint_states'))
        self.pub_load = self.data_publisher(Float64MultiArray, self.value('topics.load_force'))
        self.measurement_wire = wire.StampedWire(msg_adapters.MEASUREMENT)
        self.load_wire = wire.StampedWire(msg_adapters.LOAD_FORCE)
        self.data_subscription(
            Float64MultiArray, self.value('topics.valve_command'), self.on_command, raw=True)
        max_samples = int(round(self.value('run_duration') / self.value('sample_time')))
        if self.lockstep:
            self.sequence = sequencing.LockstepPlant(sequencing.LockstepSettings(
                self.value('start_subscribers'), self.value('start_delay'),
                self.value('lockstep_resend_period'), self.value('lockstep_resend_period'),
                max_samples))
            self.pub_clock = self.create_publisher(Clock, '/clock', 10)
            self.create_timer(self.value('lockstep_resend_period') / 4.0, self.lockstep_watch,
                              clock=self.wall_clock)
            self.get_logger().info('lockstep: waiting for '
                                   f'{self.value("start_subscribers")} subscriber(s)')
        else:
            self.sequence = sequencing.RealtimePlant(sequencing.RealtimeSettings(
                self.value('sample_time'),
                self.value('command_timeout_samples') * self.value('sample_time'),
                max_samples=max_samples,
                min_subscribers=self.value('start_subscribers'),
                start_delay=self.value('start_delay')))
            self.create_timer(self.value('sample_time'), self.realtime_tick,
                              clock=self.wall_clock)
            self.get_logger().info('realtime: sampling every '
                                   f'{self.value("sample_time") * 1e3:g} ms')
        self.started_wall = None

    def build_snapshot(self, values):
        """Return the PlantParams of the core."""
        return plant.plant_params(values)

    def warm_up(self):
        """Load the compiled step and measurement now, not at the first sample."""
        plant.step(self.state.copy(),
                   plant.hold_command(self.held_command.copy(), 0.0, self.snapshot),
                   self.snapshot)
        plant.measure(self.state.copy(), self.sensor_state.copy(), self.snapshot,
                      self.measurement)

    # -- one sample -----------------------------------------------------------------------

    def publish_state(self, sample):
        """Measure the state of sample k and publish it: the loop's message first."""
        params = self.snapshot
        plant.measure(self.state, self.sensor_state, params, self.measurement)
        if self.lockstep:
            stamp_ns = msg_adapters.sample_stamp_ns(sample, params.sample_time)
        else:
            stamp_ns = self.clock_ns()
        measurement = self.measurement_wire.encode(sample, stamp_ns, self.measurement)
        self.send(self.pub_measurement, measurement)
        logging = [(self.pub_load, self.load_wire.encode(
            sample, stamp_ns, [plant.true_load_force(self.state, params)]))]
        # For the standard tools only, so only when someone listens (a message object
        # costs about 20 us to build and send).
        if self.pub_joint.get_subscription_count():
            position, velocity, piston_pressure, rod_pressure, _ = self.measurement
            logging.append((self.pub_joint, msg_adapters.encode_joint_state(
                self.joint_name, stamp_ns, position, velocity,
                actuator.force(piston_pressure, rod_pressure, params))))
        if self.lockstep and self.pub_clock.get_subscription_count():
            sec, nanosec = msg_adapters.split_ns(stamp_ns)
            logging.append((self.pub_clock, Clock(clock=Time(sec=sec, nanosec=nanosec))))
        for publisher, message in logging:
            self.send(publisher, message)
        self.last_sent = [(self.pub_measurement, measurement)] + logging

    def send_last(self):
        """Publish the current sample's messages again (a resend in lockstep)."""
        for publisher, message in self.last_sent:
            self.send(publisher, message)

    # -- lockstep -------------------------------------------------------------------------

    def lockstep_watch(self):
        """Start once subscribed; resend a state nobody answered; report a stall."""
        if self.sequence.finished or not self.context.ok():
            return   # finish() shut the context down: a timer already due may still run
        now = base.wall_time()
        action = self.sequence.poll(now, self.subscriber_count(self.pub_measurement))
        if action == sequencing.START:
            self.started_wall = now
            self.get_logger().info('lockstep: sample 0 sent, the loop runs')
            self.publish_state(self.sequence.sample)
        elif action == sequencing.RESEND:
            self.send_last()
        stalled = self.sequence.stalled_for(now)
        if stalled:
            self.condition('stalled', DiagnosticStatus.WARN,
                           f'stalled: no command for sample {self.sequence.sample} for '
                           f'{stalled:.1f} s')
        else:
            self.condition('stalled', None)

    def on_command(self, message):
        """Take the valve command; in lockstep, advance when it answers the current sample."""
        decoded = self.decode('valve_command', self.command_wire.decode_sampled, message)
        if decoded is None:
            return
        sample, _, commands = decoded
        now = base.wall_time()
        if not self.lockstep:
            if self.sequence.on_command(sample, float(commands[0]), now) == \
                    sequencing.STALE_COMMAND:
                self.drop('valve_command', msg_adapters.MessageError(
                    wire.STALE_LABEL,
                    f'valve command of sample {sample} at sample {self.sequence.sample}: '
                    'older than the command timeout or ahead of the present sample'))
            return
        if self.sequence.on_command(sample, now) != sequencing.ADVANCE:
            return
        if not self.advance(float(commands[0])):
            return
        if self.sequence.finished:
            self.finish()
            return
        self.publish_state(self.sequence.sample)

    def advance(self, command):
        """
        Step the plant under ``command``; on a non-finite state, stop (False).

        With ``computation_delay_samples`` 1 the plant applies the previous sample's command
        (plant.hold_command), as the offline loop does, so lockstep still equals edob-sim.
        """
        applied = plant.hold_command(self.held_command, command, self.snapshot)
        if plant.step(self.state, applied, self.snapshot) > 0:
            self.pressure_clamp_samples += 1
        if np.all(np.isfinite(self.state)):
            return True
        self.sequence.finished = True
        self.fatal('non_finite_state', f'plant state not finite after sample '
                   f'{self.sequence.sample - 1} (command {command:g} V): the simulation stops')
        return False

    def report_timeout(self):
        """Report the realtime command timeout once when it starts and while it lasts."""
        timed_out = self.sequence.timed_out
        if timed_out == self.has_condition('command_timeout'):
            return
        if timed_out:
            message = (f'no valve command for {self.value("command_timeout_samples")} sample '
                       f'times: valve at its safe value 0 V from sample {self.sequence.sample}')
            self.condition('command_timeout', DiagnosticStatus.ERROR, message)
            self.get_logger().warning(message)
        else:
            self.condition('command_timeout', None)
            self.get_logger().info(f'valve commands resumed at sample {self.sequence.sample}')

    def finish(self):
        """Stop at run_duration: report and shut down so the process exits."""
        elapsed = base.wall_time() - (self.started_wall or base.wall_time())
        samples = self.sequence.sample
        rate = f', {samples / elapsed:.1f} samples/s of wall time' if elapsed > 0 else ''
        self.get_logger().info(f'run_duration reached after {samples} samples in '
                               f'{elapsed:.3f} s{rate}')
        self.publish_diagnostics()
        self.wait_for_acks()   # the last samples reach the recorder before the context ends
        rclpy.try_shutdown(context=self.context)

    # -- realtime -------------------------------------------------------------------------

    def realtime_tick(self):
        """Sample on the wall clock: hold the newest command (or 0 V after the timeout)."""
        if self.sequence.finished or not self.context.ok():
            return
        now = base.wall_time()
        tick = self.sequence.tick(now, self.subscriber_count(self.pub_measurement))
        if tick is None:
            return   # the loop is not connected yet
        advance, command = tick
        if not advance:
            self.get_logger().info('realtime: sample 0 sent, the loop runs')
        if advance:
            if not self.advance(command):
                return
            if self.sequence.finished:
                self.finish()
                return
        self.report_timeout()
        # Noted before the publish: in the direct loop the command comes back inside it.
        self.sequence.sent(self.sequence.sample, base.wall_time())
        self.publish_state(self.sequence.sample)
        self.flush_direct()

    def diagnostic_values(self):
        """Report the sample counter, the clock mode, the pressure clamp and watchdog commands."""
        values = {'sample': self.sequence.sample, 'clock_mode': self.value('clock_mode'),
                  'pressure_clamp_samples': self.pressure_clamp_samples}
        if not self.lockstep:
            values['watchdog_commands'] = self.sequence.watchdog_commands
        return values

    def extra_statuses(self):
        """In realtime, a 'plant_sim: realtime' status with misses and latencies."""
        if self.lockstep:
            return []
        figures = self.sequence.figures()
        level = DiagnosticStatus.OK if figures['deadline_misses'] == 0 else DiagnosticStatus.WARN
        message = (f'{figures["deadline_misses"]} deadline misses in {figures["samples"]} '
                   f'samples ({figures["deadline_miss_percent"]:.3f} %)')
        return [DiagnosticStatus(level=level, name='plant_sim: realtime', message=message,
                                 hardware_id='edob_hydraulics',
                                 values=base.key_values(figures))]

    def last_words(self):
        """Return the realtime summary."""
        if self.lockstep:
            return []
        return ['realtime summary: ' + ', '.join(
            f'{key}={value:.4g}' if isinstance(value, float) else f'{key}={value}'
            for key, value in self.sequence.figures().items())]

    # -- faults -------------------------------------------------------------------------------

    def worker_failed(self, name, error):
        """End the plant for a callback that raised: sampling stops first, then the ERROR."""
        if self.sequence.finished and self.exit_code:
            return   # the node is ending already
        self.sequence.finished = True   # the timers and the command compute nothing more
        self.held_command[:] = 0.0
        if self.last_sent is None:
            last = 'no sample was published'
        else:
            last = (f'no sample published after sample '
                    f'{self.measurement_wire.decode(self.last_sent[0][1])[0]}')
        self.fatal(f'thread {name}', f'thread {name} failed: {base.failure_text(error)}; '
                                     f'valve at 0 V, {last}; the node stops (exit 1)')


def main(args=None):
    """Run plant_sim."""
    return runner.main_for(NODE_NAME, PlantSim, args)


if __name__ == '__main__':
    raise SystemExit(main())
