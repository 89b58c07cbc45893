"""output_covariances (many outputs at once) is ros_covariances of each output."""

import numpy as np

from rins_core.filter_nav import FilterSettings
from rins_core.nav_covariance import output_covariances, ros_covariances
from rins_core.rotation import dcm_from_quat


def test_output_covariances_are_ros_covariances_of_each_output() -> None:
    rng = np.random.default_rng(5)
    layout = FilterSettings(scale_factor_states=True, installation_states=True).layout()
    n, M, K = layout.size, 7, 3
    A = rng.standard_normal((K, n, n)) * 1e-3
    P = A @ np.swapaxes(A, -1, -2) + 1e-9 * np.eye(n)
    P_index = rng.integers(0, K, M)
    q = rng.standard_normal((2, M, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    states = {'latitude': 0.53 + 1e-4 * rng.standard_normal(M),
              'height': rng.standard_normal(M), 'C_b_n': dcm_from_quat(q[0]),
              'v_n': rng.standard_normal((M, 3)), 'C_m_b': dcm_from_quat(q[1]),
              'w_im_m': 0.1 * rng.standard_normal((M, 3))}
    common = {'origin': (0.53, 2.1, 3.0), 'gyro_arw': np.array([1e-6, 2e-6, 3e-6]),
              'dt': 0.01, 'height_sigma': 1.0, 'vertical_velocity_sigma': 0.01}
    batched = output_covariances(P, P_index, layout, **states, **common)
    for i in range(M):
        one = ros_covariances(P[P_index[i]], layout, **{k: v[i] for k, v in states.items()},
                              **common)
        for many, single in zip(batched, one, strict=True):
            # Same maps, the products grouped otherwise: round-off of the largest entry.
            np.testing.assert_allclose(many[i], single, rtol=0,
                                       atol=1e-13 * np.abs(single).max())
            assert np.array_equal(many[i], many[i].T)
