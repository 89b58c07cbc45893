"""
A study killed with ``kill -9`` leaves no worker computing on (rins_bringup.workers).

Real processes: ``rins align-study`` with one worker on a 72 h navigation job (tens of
seconds of work), the command killed while the worker computes; the worker must be gone
within seconds, not at the end of its job.
"""

import os
from pathlib import Path
import signal
import subprocess

from live import RINS, _children, _cmdline, process_state, wait_for

GONE_WITHIN_S = 10.0
"""A worker's SIGTERM comes as its parent exits; the rest is scheduling on a busy host."""


def test_a_killed_study_takes_its_worker_with_it(tmp_path: Path) -> None:
    log = (tmp_path / 'study.log').open('w')
    study = subprocess.Popen([*RINS, 'align-study', '--parts', 'navigation', '--seeds', '1',
                              '--hours', '72', '--jobs', '1', '--out', str(tmp_path / 'out')],
                             stdout=log, stderr=subprocess.STDOUT, env={**os.environ})
    workers: list[int] = []

    def worker_started() -> bool:
        assert study.poll() is None, (tmp_path / 'study.log').read_text()[-3000:]
        workers[:] = [pid for pid in _children(study.pid)
                      if any('spawn_main' in a for a in _cmdline(pid))]
        return bool(workers)

    try:
        wait_for(worker_started, timeout_s=120, what='a worker process of the study')
        # The first of the four jobs (2 mountings x 2 starts) done: the worker is in the next.
        wait_for(lambda: 'navigation: 1/4 runs' in (tmp_path / 'study.log').read_text(),
                 timeout_s=300, what='the first job of the study')
        assert study.poll() is None, 'the job must still be running when the study is killed'
        os.kill(study.pid, signal.SIGKILL)
        study.wait()
        wait_for(lambda: all(process_state(pid) in ('', 'Z') for pid in workers),
                 timeout_s=GONE_WITHIN_S, what=f'the workers {workers} ending')
    finally:
        for pid in workers:
            if process_state(pid) not in ('', 'Z'):
                os.kill(pid, signal.SIGKILL)
        log.close()
