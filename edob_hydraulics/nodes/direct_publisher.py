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
direct_publisher: the direct loop's topics, published from a process of their own.

edob_container ``--loop direct`` starts it (``PublishingProcess``) and writes every message
of the loop to it down a pipe, serialized (``sequencing/mirror.py``); it publishes each on
its topic with the loop node's QoS, so the recorder, ``ros2 topic echo`` and the rest see
the topic contract while the sample thread never calls the middleware. It ends when the pipe
closes (the container ending, however it ends), once its reliable subscribers have what it
published. Ctrl-C reaches it with its process group: it ignores it, and ends with the pipe.
"""

import argparse
import importlib
import json
import os
import signal
import subprocess
import sys
import time

from edob_hydraulics.sequencing import mirror
import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

NODE_NAME = 'direct_publisher'
READ_SIZE = 1 << 16
ACK_TIMEOUT = 5.0           # [s] for the reliable subscribers, at the end
# [messages] kept per topic for a subscriber that lags (the recorder, at normal priority
# beside a busy process): 10 s at 1 kHz, where the loop's nodes keep 1 s (base.DATA_QOS).
HISTORY_DEPTH = 10000
END_TIMEOUT = 10.0          # [s] the container waits this long for it to end, then kills it


def serialize(message):
    """Return the CDR bytes of ``message``; a message already serialized is passed on."""
    if isinstance(message, (bytes, bytearray, memoryview)):
        return bytes(message)
    return serialize_message(message)


def describe(publisher):
    """Return ``publisher``'s topic, message type and QoS as the DECLARE frame carries them."""
    message_type = publisher.msg_type
    qos = publisher.qos_profile
    return {'topic': publisher.topic_name,
            'type': f'{message_type.__module__.split(".")[0]}/msg/{message_type.__name__}',
            'depth': qos.depth, 'history': int(qos.history),
            'reliability': int(qos.reliability), 'durability': int(qos.durability)}


def message_class(type_name):
    """Return the message class ``package/msg/Name`` names."""
    package, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def qos_of(description):
    """Return the QoSProfile a DECLARE frame describes, its history HISTORY_DEPTH at least."""
    return QoSProfile(depth=max(description['depth'], HISTORY_DEPTH),
                      history=HistoryPolicy(description['history']),
                      reliability=ReliabilityPolicy(description['reliability']),
                      durability=DurabilityPolicy(description['durability']))


class PublishingProcess:
    """
    The loop process's side: start direct_publisher, feed it, end it (DirectRouter's).

    ``start`` spawns it with the pipe's read end; ``close`` writes what is left, closes the
    pipe and waits for the process to end (bounded; then it is killed).
    """

    def __init__(self):
        self.framing = mirror.MirroredPublishing(serialize, describe)
        self.process = None

    def publish(self, publisher, message):
        """Frame one message (the Outbox's publish)."""
        self.framing.publish(publisher, message)

    def end_batch(self):
        """Write the sample's messages (one non-blocking write)."""
        self.framing.end_batch()

    @property
    def dropped(self):
        """Return the messages dropped on the way to the publishing process."""
        return self.framing.dropped

    @property
    def after_close(self):
        """Return the messages sent once the run had ended (not published)."""
        return self.framing.after_close

    @property
    def broken(self):
        """Return True once the publishing process has gone."""
        return self.framing.broken

    def start(self, namespace='/'):
        """Spawn the publishing process (same process group: a group kill ends it too)."""
        if self.process is not None:
            return
        read_end, write_end = os.pipe()
        try:
            self.process = subprocess.Popen(
                [sys.executable, '-m', __name__, '--fd', str(read_end),
                 '--namespace', namespace or '/'],
                pass_fds=(read_end,), stdin=subprocess.DEVNULL)
        except OSError:
            os.close(write_end)
            raise
        finally:
            os.close(read_end)
        self.framing.attach(mirror.PipeWriter(write_end))

    def close(self):
        """Write what is left, close the pipe, wait for the process to end."""
        self.framing.finish()
        if self.process is None:
            return
        try:
            self.process.wait(END_TIMEOUT)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


def publish_stream(node, fd):
    """Publish every frame read from ``fd`` until its end; return the messages published."""
    reader = mirror.FrameReader()
    publishers = {}
    published = 0
    while True:
        data = os.read(fd, READ_SIZE)
        if not data:
            return publishers, published
        for kind, index, payload in reader.feed(data):
            if kind == mirror.DECLARE:
                description = json.loads(payload)
                publishers[index] = node.create_publisher(
                    message_class(description['type']), description['topic'],
                    qos_of(description))
            else:
                publishers[index].publish(payload)
                published += 1


def main(args=None):
    """Publish the loop's stream until it ends; return the exit code."""
    parser = argparse.ArgumentParser(prog=NODE_NAME)
    parser.add_argument('--fd', type=int, required=True)
    parser.add_argument('--namespace', default='/')
    own = parser.parse_args(sys.argv[1:] if args is None else args)
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, signal.SIG_IGN)   # it ends with the pipe, after the last message
    rclpy.init(args=[], signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node(NODE_NAME, namespace=own.namespace,
                             start_parameter_services=False)
    code = 0
    try:
        publishers, published = publish_stream(node, own.fd)
        deadline = time.monotonic() + ACK_TIMEOUT
        for publisher in publishers.values():
            left = max(deadline - time.monotonic(), 0.0)
            publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=left))
    except (mirror.FrameError, KeyError, ValueError) as error:
        print(f"{NODE_NAME}: error: the stream is not the loop's ({error})", file=sys.stderr)
        code = 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    raise SystemExit(main())
