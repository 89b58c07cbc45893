"""The nav node's serialised imu/data are the bytes of the messages it used to build."""

import numpy as np

from rins_core.trajectory import default_scenario
from rins_core.turntable import mounting_matrix
from rins_nav.messages import ImuDataEncoder, imu_data_messages
from rins_nav.navigator import Navigator
from rins_ros.cdr import serialize_wire

P = 10_000_000  # 100 Hz


def test_encoded_imu_data_equals_the_built_messages() -> None:
    nav = Navigator(scenario=default_scenario(), C_m_p=mounting_matrix('body_diagonal'),
                    calibration=None, output_rate_hz=10.0, every_sample=True)
    rng = np.random.default_rng(2)
    # A turning outer gimbal, so the covariances rotate from sample to sample.
    for k in range(41):
        nav.add_joint_state(k * P, 0.1 * k * 0.01, 0.3, 0.1, 0.0)
        if k:
            nav.add_imu(k * P, [1e-3, 2e-3, 0.1], [0.1, 0.2, 9.8])
    solution = nav.step()
    assert len(solution) == 40
    w_cov = rng.normal(size=9) * 1e-9
    a_cov = rng.normal(size=9) * 1e-7
    encoded = ImuDataEncoder(frame_prefix='ins_b').encode(solution, w_cov, a_cov)
    built = imu_data_messages(solution, w_cov, a_cov, frame_prefix='ins_b')
    assert len(encoded) == len(built) == 40
    assert [serialize_wire(m) for m in built] == encoded
    # Not a constant: the covariances in base_link follow the outer gimbal.
    assert len({e[-144:] for e in encoded}) == 40
