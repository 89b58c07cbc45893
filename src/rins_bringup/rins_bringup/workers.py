"""
Processes a command starts for its work, ending with the command.

A study or a batch (``rins calibrate --study``, ``rins align-study``, ``rins simulate`` and
``compare`` on several cores) runs in worker processes. If the command dies without
stopping them (``kill -9``, out of memory), a plain ``ProcessPoolExecutor`` worker computes
its job on to the end with nobody to take the result: minutes of CPU on a shared machine.
Here each worker asks Linux for a signal when its parent exits (``PR_SET_PDEATHSIG``), the
same arrangement as ``rins launch``'s nodes.
"""

from concurrent.futures import ProcessPoolExecutor
import ctypes
import multiprocessing
from multiprocessing.context import SpawnContext
from multiprocessing.managers import SyncManager
import os
from pathlib import Path
import signal

PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal this process gets when its parent thread exits."""


def signal_when_parent_dies(signum: int, parent_pid: int | None = None) -> None:
    """
    Ask Linux to send ``signum`` to this process once its parent exits.

    With ``parent_pid``, a parent that already died before the request (the request then
    never fires) ends this process at once with the same signal.
    """
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signum)
    if parent_pid is not None and os.getppid() != parent_pid:
        os.kill(os.getpid(), signum)


def spawn_context() -> SpawnContext:
    """'spawn': a worker inherits no threads, locks or numba state from the command."""
    return multiprocessing.get_context('spawn')


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` spawned processes, each terminated (SIGTERM) if the command dies."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=spawn_context(),
                               initializer=signal_when_parent_dies,
                               initargs=(signal.SIGTERM, os.getpid()))


def worker_manager() -> SyncManager:
    """A started manager process (shared queues for the workers), ending with the command."""
    manager = SyncManager(ctx=spawn_context())
    manager.start(signal_when_parent_dies, (signal.SIGTERM, os.getpid()))
    return manager


def children_by_parent() -> dict[int, list[int]]:
    """Every living process's children, from the parent fields of /proc/PID/stat."""
    children: dict[int, list[int]] = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text()
        except OSError:
            continue  # gone meanwhile
        # The name in parentheses may hold spaces: the fields after its ')' are fixed.
        ppid = int(stat[stat.rindex(')') + 2:].split()[1])
        children.setdefault(ppid, []).append(int(entry.name))
    return children


def process_tree(root: int) -> list[int]:
    """``root`` and its living descendants."""
    children = children_by_parent()
    tree, todo = [], [root]
    while todo:
        pid = todo.pop()
        tree.append(pid)
        todo.extend(children.get(pid, []))
    return tree
