"""
A node that is slow to stop says why, and any rins process shows its stacks on request.

Real processes and real signals: an IMU simulator fed by a joint-state source that never
stops publishing drains until its limit and logs each phase of the stop; SIGUSR1 makes it
print the Python stack of every thread (what ``rins launch`` asks of a process that does
not stop in time, before killing it) and go on running.
"""

from pathlib import Path
import signal
import subprocess
import sys

from live import NODE_EXECUTABLES, PERIOD_NS, BackgroundNode, wait_for

from rins_ros.node_main import DRAIN_LIMIT_S


class EndlessJointStates(BackgroundNode):
    """A bystander publishing joint states on the sample grid until closed."""

    def __init__(self) -> None:
        from sensor_msgs.msg import JointState

        from rins_ros.topics import JOINT_STATES

        super().__init__('endless_joint_states')
        self._publisher = self.node.create_publisher(JointState, JOINT_STATES.name,
                                                     JOINT_STATES.qos)
        self._k = 0
        self._message = JointState(name=['outer', 'inner'], position=[0.0, 0.0],
                                   velocity=[0.0, 0.0])
        self.node.create_timer(0.02, self._publish)
        self.start_spinning()

    def _publish(self) -> None:
        stamp_ns = self._k * PERIOD_NS
        self._message.header.stamp.sec, self._message.header.stamp.nanosec = divmod(
            stamp_ns, 1_000_000_000)
        self._publisher.publish(self._message)
        self._k += 1


def test_a_node_drained_by_an_endless_publisher_logs_its_slow_stop_and_dumps_stacks(
        tmp_path: Path) -> None:
    log = tmp_path / 'imu_sim.log'
    executable = Path(sys.prefix) / NODE_EXECUTABLES['imu_sim_node']
    with EndlessJointStates(), log.open('w') as out:
        process = subprocess.Popen([str(executable)], stdout=out, stderr=subprocess.STDOUT)
        try:
            wait_for(lambda: 'sample period' in log.read_text() or process.poll() is not None,
                     timeout_s=60, what='the IMU simulator taking joint states')
            assert process.poll() is None, log.read_text()[-3000:]

            process.send_signal(signal.SIGUSR1)
            wait_for(lambda: 'spin_until_stopped' in log.read_text(), timeout_s=20,
                     what='the stack dump')
            assert process.poll() is None, 'the stack dump must not stop the process'
            stacks = log.read_text()
            assert 'node_main.py' in stacks and 'File "' in stacks, stacks[-3000:]

            process.send_signal(signal.SIGINT)
            # Draining stops at its limit; then the acknowledgements (none wanted: no
            # subscriber) and the shutdown, well within the rest.
            status = process.wait(timeout=DRAIN_LIMIT_S + 30)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
    text = log.read_text()
    assert status == 0, text[-3000:]
    slow = [line for line in text.splitlines() if 'slow stop' in line]
    assert len(slow) == 1, text[-3000:]
    assert f'drain {DRAIN_LIMIT_S:.0f}.' in slow[0], slow[0]
    assert f'(the {DRAIN_LIMIT_S:g} s limit, ' in slow[0], slow[0]
    assert 'acknowledgements' in slow[0], slow[0]
