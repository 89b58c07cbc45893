"""
``rins nav`` on a bag of ``rins simulate --record-imu``: the node's code path, same result.
"""

from pathlib import Path
import subprocess

import numpy as np
import pytest
from sensor_msgs.msg import NavSatFix

from rins_bringup.bag import BagWriter, bag_topics, read_bag

RINS = str(Path(__file__).resolve().parents[2] / '.venv' / 'bin' / 'rins')


def odometry_rows(bag: Path) -> np.ndarray:
    rows = []
    for _, _, stamp, m in read_bag(bag, ['/nav/odometry']):
        p, q = m.pose.pose.position, m.pose.pose.orientation
        v, w = m.twist.twist.linear, m.twist.twist.angular
        assert (m.header.frame_id, m.child_frame_id) == ('odom', 'base_link')
        assert stamp == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        rows.append([stamp, p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z, w.x, w.y, w.z])
    return np.array(rows)


@pytest.fixture(scope='module')
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('simulate') / 'run'
    subprocess.run([RINS, 'simulate', '--record-imu', '--hours', '0.02', '--mount',
                    'body_diagonal', '--out', str(out)], check=True, capture_output=True)
    return out / 'bag'


def test_nav_of_a_recorded_bag_equals_the_recorded_solution(recorded: Path,
                                                             tmp_path: Path) -> None:
    config = tmp_path / 'nav.yaml'
    config.write_text('nav_node:\n  ros__parameters:\n    mount: body_diagonal\n')
    out = tmp_path / 'not' / 'yet' / 'nav'  # the folders a new bag's path names are made
    done = subprocess.run([RINS, 'nav', '--bag', str(recorded), '--out', str(out),
                           '--config', str(config)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert '7200 samples, 72 solutions, 0 issues (ok)' in done.stderr
    topics = bag_topics(out)
    assert topics['/nav/odometry'] == ('nav_msgs/msg/Odometry', 72)
    assert topics['/nav/fix'] == ('sensor_msgs/msg/NavSatFix', 72)
    ours, theirs = odometry_rows(out), odometry_rows(recorded)
    np.testing.assert_array_equal(ours[:, 0], theirs[:, 0])
    # Same code and inputs; only the increments differ, rate * dt recovered from the
    # recorded dtheta / dt (~1 ulp). Round-off: ~1e-15 rad of attitude, which tilts g into
    # ~1e-15 * 9.8 m/s^2 * 72 s ~ 1e-12 m/s of velocity; position identical to the print.
    # Tolerances: 1 um, 1e-12 (quaternion), 1e-10 m/s, 1e-13 rad/s: far below any real
    # difference (a gimbal rate step missed is ~4e-8 rad).
    tolerance = np.array([1e-6] * 3 + [1e-12] * 4 + [1e-10] * 3 + [1e-13] * 3)
    worst = np.max(np.abs(ours[:, 1:] - theirs[:, 1:]), axis=0)
    assert np.all(worst < tolerance), worst


def test_bad_input_exits_2_before_work(recorded: Path, tmp_path: Path) -> None:
    def nav(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([RINS, 'nav', *args], capture_output=True, text=True)

    missing = nav('--bag', str(tmp_path / 'nothing'), '--out', str(tmp_path / 'a'))
    assert missing.returncode == 2 and 'not found' in missing.stderr
    exists = nav('--bag', str(recorded), '--out', str(recorded))
    assert exists.returncode == 2 and 'exists already' in exists.stderr
    with BagWriter(tmp_path / 'joints_only') as bag:
        bag.add_topic('/turntable/joint_states', 'sensor_msgs/msg/JointState')
    lacking = nav('--bag', str(tmp_path / 'joints_only'), '--out', str(tmp_path / 'b' / 'c'))
    assert lacking.returncode == 2 and 'no /imu/data_raw messages' in lacking.stderr
    assert not (tmp_path / 'a').exists() and not (tmp_path / 'b').exists()


def test_nav_with_alignment_equals_the_batch_run(tmp_path: Path) -> None:
    """``rins nav --start align`` on a bag of ``rins simulate --start align``: same solution."""
    run = tmp_path / 'run'
    subprocess.run([RINS, 'simulate', '--record-imu', '--hours', '0.01', '--mount',
                    'body_diagonal', '--start', 'align', '--align-minutes', '3', '--out',
                    str(run)], check=True, capture_output=True)
    config = tmp_path / 'nav.yaml'
    config.write_text('nav_node:\n  ros__parameters:\n    mount: body_diagonal\n')
    out = tmp_path / 'nav'
    done = subprocess.run([RINS, 'nav', '--bag', str(run / 'bag'), '--out', str(out),
                           '--config', str(config), '--start', 'align', '--align-minutes',
                           '3'], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    # 3 min of alignment, then 36 s of navigation at 1 Hz (the alignment's end included).
    assert '21600 samples, 37 solutions, 0 issues (ok)' in done.stderr
    ours, theirs = odometry_rows(out), odometry_rows(run / 'bag')
    np.testing.assert_array_equal(ours[:, 0], theirs[:, 0])
    # As for start truth above, the inputs differ by ~1 ulp (rate * dt). The alignment's
    # heading is ill-conditioned: the batch's own filter navigator fed increments 1 ulp off
    # moves by 1.0e-10 rad of heading and 2.5e-10 m/s (measured; tests/nav/
    # test_navigator_filter.py), hence 1 um, 1e-9 (quaternion), 1e-9 m/s, 1e-13 rad/s.
    tolerance = np.array([1e-6] * 3 + [1e-9] * 4 + [1e-9] * 3 + [1e-13] * 3)
    worst = np.max(np.abs(ours[:, 1:] - theirs[:, 1:]), axis=0)
    assert np.all(worst < tolerance), worst
    fixes = [m for _, _, _, m in read_bag(out, ['/nav/fix'])]
    # NO_FIX at each output second of the alignment (1 .. 179 s), then fixes with the
    # covariance from the filter.
    aligning = [f for f in fixes if f.status.status == f.status.STATUS_NO_FIX]
    assert len(aligning) == 179
    assert {f.position_covariance_type for f in aligning} == {NavSatFix.COVARIANCE_TYPE_UNKNOWN}
    navigating = fixes[len(aligning):]
    assert len(navigating) == 37 and all(f.status.status == f.status.STATUS_FIX
                                         for f in navigating)
    assert {f.position_covariance_type for f in navigating} == {NavSatFix.COVARIANCE_TYPE_KNOWN}
    odometry = [m for _, _, _, m in read_bag(out, ['/nav/odometry'])]
    assert all(min(m.pose.covariance[i * 7] for i in range(6)) > 0.0 for m in odometry)
    assert all(min(m.twist.covariance[i * 7] for i in range(6)) > 0.0 for m in odometry)


# 3 min of alignment, then 72 s of navigation with a position fix every 20 s (sigma 5 m):
# the batch keeps its covariance at the alignment's end and at each fix epoch (its
# covariance_every_s, 60 s, adds none in between here), the live path at every second.
AIDED = 'nav_node:\n  ros__parameters:\n    aiding_position_period_s: 20.0\n'


def _covariances(bag: Path) -> dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Pose, twist and fix covariance of each /nav/odometry and /nav/fix stamp (ns)."""
    odometry = {stamp: (np.array(m.pose.covariance).reshape(6, 6),
                        np.array(m.twist.covariance).reshape(6, 6))
                for _, _, stamp, m in read_bag(bag, ['/nav/odometry'])}
    fixes = {stamp: np.array(m.position_covariance).reshape(3, 3)
             for _, _, stamp, m in read_bag(bag, ['/nav/fix'])
             if m.status.status == m.status.STATUS_FIX}
    assert odometry.keys() == fixes.keys()
    return {s: (*odometry[s], fixes[s]) for s in sorted(odometry)}


def test_batch_bag_covariances_are_the_live_ones(tmp_path: Path) -> None:
    """
    ``rins simulate --start align`` writes the filter's covariances as ``rins nav`` does.

    At the epochs where the batch keeps its covariance (the end of the alignment, the fix
    epochs) both are the same P through the same ``ros_covariances``; between them the batch
    carries the last kept one: the fix covariance (whose map depends on the latitude
    alone) is then the live one of that epoch.
    """
    from rins_bringup.run_config import RunOptions, build_run_config
    from rins_core.batch import run_batch

    config = tmp_path / 'aided.yaml'
    config.write_text(AIDED)
    run = tmp_path / 'run'
    subprocess.run([RINS, 'simulate', '--record-imu', '--hours', '0.02', '--config',
                    str(config), '--start', 'align', '--align-minutes', '3', '--out',
                    str(run)], check=True, capture_output=True)
    out = tmp_path / 'nav'
    done = subprocess.run([RINS, 'nav', '--bag', str(run / 'bag'), '--out', str(out),
                           '--config', str(config), '--start', 'align', '--align-minutes',
                           '3'], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    batch, live = _covariances(run / 'bag'), _covariances(out)
    assert batch.keys() == live.keys() and len(batch) == 73  # 180 s .. 252 s at 1 Hz
    # The batch's own filter track says where it kept P (its NEES is computed there).
    track = run_batch(build_run_config(config, RunOptions(
        hours=0.02, start='align', align_minutes=3.0))).filter_track
    assert track is not None
    kept = {int(round(t * 1e9)) for t in track.time[np.isfinite(track.nees)]}
    stamps = sorted(batch)
    at_kept = [s for s in stamps if s in kept]
    # The alignment's end and the fixes at 200, 220, 240 s.
    assert [s // 10**9 for s in at_kept] == [180, 200, 220, 240]
    # Tolerance: the two filters' P agree to round-off (grouped against single-epoch
    # propagation) and the states the maps use differ by < 1e-9 rad and m/s (test above):
    # measured at most 1.5e-13 of each matrix's largest entry. 1e-10 leaves room for other
    # platforms' round-off and still catches a wrong map, a P one second stale (the
    # position variance grows by 1e-2 relative per second after the alignment) or a
    # missing term.
    for s in at_kept:
        for ours, theirs in zip(batch[s], live[s], strict=True):
            np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-10 * np.abs(theirs).max())
    previous = None
    for s in stamps:
        previous = s if s in kept else previous
        assert previous is not None
        fix_batch, fix_kept, fix_live = batch[s][2], live[previous][2], live[s][2]
        # The map's (R_N + h) cos L at the output's latitude, not the epoch's: tan(L) dL,
        # 6e-9 relative measured; 1e-7 allows dL up to 0.3 m and catches 1 s of growth.
        np.testing.assert_allclose(fix_batch, fix_kept, rtol=0,
                                   atol=1e-7 * np.abs(fix_kept).max())
        if s != previous:  # pure inertial since the kept epoch: the live one has grown
            assert fix_live[0, 0] > fix_batch[0, 0] and fix_live[1, 1] > fix_batch[1, 1]
    # During the alignment: STATUS_NO_FIX with unknown covariance, and no odometry, as live.
    fixes = [m for _, _, _, m in read_bag(run / 'bag', ['/nav/fix'])]
    aligning = [f for f in fixes if f.status.status == f.status.STATUS_NO_FIX]
    assert [f.header.stamp.sec for f in aligning] == list(range(1, 180))
    assert {f.position_covariance_type for f in aligning} == {NavSatFix.COVARIANCE_TYPE_UNKNOWN}
    navigating = fixes[len(aligning):]
    assert {f.position_covariance_type for f in navigating} == {NavSatFix.COVARIANCE_TYPE_KNOWN}
    live_aligning = [m for _, _, _, m in read_bag(out, ['/nav/fix'])
                     if m.status.status == m.status.STATUS_NO_FIX]
    assert [(f.latitude, f.longitude, f.altitude) for f in aligning] == [
        (f.latitude, f.longitude, f.altitude) for f in live_aligning]
