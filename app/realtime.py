"""Real-time scheduling for a control loop thread (Linux SCHED_FIFO), asked for and never required.

    raise_thread_priority(50, log)   # on the loop thread itself, before its first cycle

A thread at SCHED_FIFO priority 1..99 runs before every normal thread on its CPU (a browser doing
software WebGL, the dashboard), as ros2_control asks for its controller thread. Linux keeps 5% of
each second for normal threads (sched_rt_runtime_us), so a busy loop cannot lock a core. Without
the right (root, CAP_SYS_NICE, or an rtprio limit) the thread stays normal and one warning says
what would have worked.
"""

from __future__ import annotations

import logging
import os

MAX_PRIORITY = 99


def raise_thread_priority(priority: int, log: logging.Logger) -> bool:
    """Put the calling thread under SCHED_FIFO at priority (1..99; 0: leave it alone); True if it is."""
    if priority == 0:
        return False
    if not 1 <= priority <= MAX_PRIORITY:
        raise ValueError(f"real-time priority must be 0 (off) or 1..{MAX_PRIORITY}, got {priority}")
    if not hasattr(os, "sched_setscheduler"):
        log.warning("real-time priority %d: not available on this system; the loop runs at normal priority", priority)
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))  # 0: this thread (Linux)
    except PermissionError:
        log.warning(
            "real-time priority %d refused; the loop runs at normal priority. What works: run as root, "
            "grant CAP_SYS_NICE (docker run --cap-add SYS_NICE), or allow it in /etc/security/limits.conf "
            "(<user> - rtprio %d); or pass --realtime-priority 0 to not ask",
            priority,
            priority,
        )
        return False
    except OSError as e:  # e.g. a container without real-time bandwidth (EPERM comes as PermissionError)
        log.warning("real-time priority %d: %s; the loop runs at normal priority", priority, e)
        return False
    log.info("loop thread at real-time priority SCHED_FIFO %d", priority)
    return True
