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
The direct loop's pipe to its publishing process (sequencing/mirror.py), without ROS.

Frames survive any chunking of the stream; a full pipe never blocks the writer, keeps the
stream whole and counts what it drops; a reader that has gone breaks nothing but the
publishing; a declaration lost with a dropped sample is sent again; the router's end line
says what the pipe dropped.
"""

import json
import os

from edob_hydraulics.sequencing import direct, mirror
import pytest


def frames_of(data, chunk):
    reader = mirror.FrameReader()
    frames = []
    for at in range(0, len(data), chunk):
        frames += reader.feed(data[at:at + chunk])
    assert reader.pending == 0
    return frames


@pytest.mark.parametrize('chunk', [1, 3, 7, 64, 1 << 16])
def test_frames_come_back_whole_whatever_the_chunks(chunk):
    stream = (mirror.declare_frame(0, {'topic': '/a', 'type': 'std_msgs/msg/Float64MultiArray'})
              + mirror.data_frame(0, b'\x00\x01\x02') + mirror.data_frame(0, b'')
              + mirror.declare_frame(1, {'topic': '/b'}) + mirror.data_frame(1, b'x' * 300))
    frames = frames_of(stream, chunk)
    assert [(kind, index) for kind, index, _ in frames] == [
        (mirror.DECLARE, 0), (mirror.DATA, 0), (mirror.DATA, 0), (mirror.DECLARE, 1),
        (mirror.DATA, 1)]
    assert json.loads(frames[0][2])['topic'] == '/a'
    assert frames[1][2] == b'\x00\x01\x02' and frames[2][2] == b'' and frames[4][2] == b'x' * 300


def test_a_stream_that_is_not_frames_is_refused():
    with pytest.raises(mirror.FrameError, match='kind 74'):
        mirror.FrameReader().feed(b'JUNK' + bytes(16))


@pytest.fixture
def pipe():
    read_end, write_end = os.pipe()
    yield read_end, write_end
    for fd in (read_end, write_end):
        try:
            os.close(fd)
        except OSError:
            pass


def read_all(fd):
    os.set_blocking(fd, False)
    data = bytearray()
    while True:
        try:
            got = os.read(fd, 1 << 16)
        except BlockingIOError:
            return bytes(data)
        if not got:
            return bytes(data)
        data += got


def test_a_full_pipe_never_blocks_keeps_the_stream_whole_and_counts_drops(pipe):
    read_end, write_end = pipe
    writer = mirror.PipeWriter(write_end, pending_limit=4096)
    accepted = bytearray()
    for number in range(5000):          # far more than a pipe holds, nobody reading
        data = number.to_bytes(4, 'little') * 100
        if writer.write(data, count=2):
            accepted += data
    assert writer.dropped > 0 and writer.dropped % 2 == 0     # whole samples, their messages
    assert len(writer.pending) <= 4096
    received = read_all(read_end)
    writer.finish()                     # what was held, then the end of the stream
    received += read_all(read_end)
    assert received == bytes(accepted)  # in order, nothing torn, nothing twice


def test_a_reader_that_has_gone_breaks_the_pipe_not_the_writer(pipe):
    read_end, write_end = pipe
    writer = mirror.PipeWriter(write_end)
    assert writer.write(b'before', 1)
    os.close(read_end)
    assert not writer.write(b'after', 3)
    assert writer.broken and writer.dropped == 3
    assert not writer.write(b'again', 1) and writer.dropped == 4
    writer.finish()


def test_what_is_sent_once_the_pipe_is_closed_is_counted_apart(pipe):
    _, write_end = pipe
    writer = mirror.PipeWriter(write_end)
    writer.finish()
    assert not writer.write(b'late', 2)
    assert (writer.after_close, writer.dropped) == (2, 0)


class Publisher:

    def __init__(self, topic):
        self.topic = topic


def framing():
    return mirror.MirroredPublishing(lambda message: message.encode(),
                                     lambda publisher: {'topic': publisher.topic})


def test_each_topic_is_declared_once_before_its_first_message(pipe):
    read_end, write_end = pipe
    publishing = framing()
    publishing.attach(mirror.PipeWriter(write_end))
    a, b = Publisher('/a'), Publisher('/b')
    for sample in range(3):
        publishing.publish(a, f'a{sample}')
        publishing.publish(b, f'b{sample}')
        publishing.end_batch()
    frames = frames_of(read_all(read_end), 1 << 16)
    declared = {index: json.loads(payload)['topic'] for kind, index, payload in frames
                if kind == mirror.DECLARE}
    assert declared == {0: '/a', 1: '/b'}
    assert [(declared[index], payload) for kind, index, payload in frames
            if kind == mirror.DATA] == [('/a', b'a0'), ('/b', b'b0'), ('/a', b'a1'),
                                        ('/b', b'b1'), ('/a', b'a2'), ('/b', b'b2')]
    assert publishing.messages == 6 and publishing.dropped == 0


def test_a_declaration_lost_with_its_sample_is_sent_again():
    publishing = framing()
    a = Publisher('/a')
    publishing.publish(a, 'lost')
    publishing.end_batch()              # no pipe yet: dropped, its declaration with it
    assert publishing.dropped == 1
    read_end, write_end = os.pipe()
    try:
        publishing.attach(mirror.PipeWriter(write_end))
        publishing.publish(a, 'kept')
        publishing.end_batch()
        kinds = [(kind, payload) for kind, _, payload in frames_of(read_all(read_end), 64)]
        assert kinds[0][0] == mirror.DECLARE and kinds[1] == (mirror.DATA, b'kept')
    finally:
        os.close(read_end)
        publishing.finish()


class FakePublishing:

    def __init__(self):
        self.sent, self.batches, self.dropped, self.after_close = [], 0, 0, 0
        self.broken = False

    def publish(self, publisher, message):
        self.sent.append(message)

    def end_batch(self):
        self.batches += 1


def test_the_router_hands_a_sample_to_its_publishing_at_flush_and_reports_its_drops():
    publishing = FakePublishing()
    router = direct.DirectRouter(None, publishing=publishing)
    measurement = router.publisher('/measurement', object())
    router.send(measurement, 'x0')
    router.send(measurement, 'x1')
    assert publishing.sent == [] and router.flush() == 2
    assert publishing.sent == ['x0', 'x1'] and publishing.batches == 1
    publishing.dropped, publishing.broken, publishing.after_close = 5, True, 2
    line = router.summary()
    assert 'direct loop: 2 messages queued for publishing, 5 dropped' in line
    assert 'the publishing process ended early' in line and '2 sent after the end' in line
    assert router.broken and router.dropped == 5
