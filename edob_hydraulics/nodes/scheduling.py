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
Realtime priority of the loop's processes (Linux), set by ``realtime_priority``.

On a shared machine a 1 ms loop across processes misses deadlines whenever a node on its
path waits for a core. With ``realtime_priority`` above 0, the processes on the command's
path (the plant or bridge, the controller; a composed process holds them all) run with
SCHED_FIFO: the executor's thread and the threads it starts (the bridge's receive thread)
at that priority, the middleware's threads one below; the others (observer, recorder) stay
at normal priority, at a lower niceness. That needs root, CAP_SYS_NICE or
an rtprio limit; a process that may not gets one warning that says how to allow it, and
runs on unchanged. 0 (the default) leaves all scheduling alone.
"""

import os
import threading

CRITICAL = 'critical'       # on the command's path: the plant (or bridge), the controller
BACKGROUND = 'background'   # the observer (realtime uses its newest estimates), the recorder
BACKGROUND_NICENESS = 10
# What to do where the OS refuses SCHED_FIFO (the warning's second half).
HOW_TO_ALLOW = ('allow it with a line "<user> - rtprio 99" in /etc/security/limits.conf '
                '(then log in again), CAP_SYS_NICE, or run as root')


def _threads():
    try:
        return [int(tid) for tid in os.listdir('/proc/self/task')]
    except OSError:
        return [0]


def apply(priority, roles):
    """
    Set this process's scheduling for ``priority`` and the roles of its nodes.

    Parameters
    ----------
    priority : int
        SCHED_FIFO priority (1-99) for a process with a CRITICAL node; 0: change nothing.
    roles : iterable of str
        The roles of the nodes in this process.

    Returns
    -------
    tuple of (str, bool) or None
        What was done, or why it could not be and how to allow it (for the log), and
        whether it was granted; None when nothing was asked.

    """
    if priority <= 0:
        return None
    try:
        if CRITICAL in set(roles):
            # The calling thread (the executor's, and every thread it starts later: the
            # bridge's receive thread) at ``priority``; the threads already there (the
            # middleware's) one below, still above every normal process: FIFO does not
            # share a core among equal priorities, so a middleware thread that works through
            # a burst of discovery must not hold the sample's core.
            below = os.sched_param(max(priority - 1, 1))
            own = threading.get_native_id()
            for tid in _threads():
                if tid != own:
                    os.sched_setscheduler(tid, os.SCHED_FIFO, below)
            os.sched_setscheduler(own, os.SCHED_FIFO, os.sched_param(priority))
            return (f'SCHED_FIFO priority {priority} on the executor and the sample threads, '
                    f'{max(priority - 1, 1)} on every other thread'), True
        for tid in _threads():
            os.setpriority(os.PRIO_PROCESS, tid, BACKGROUND_NICENESS)
        return f'niceness {BACKGROUND_NICENESS} on every thread', True
    except (OSError, AttributeError) as error:   # no permission, or not Linux
        return (f'SCHED_FIFO priority {priority} refused ({error.strerror or error}), runs '
                f'unchanged: {HOW_TO_ALLOW}'), False
