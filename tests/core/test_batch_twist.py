"""The vehicle rate the batch run (and the nav node) report, at gimbal rate steps too."""

import numpy as np

from rins_core.batch import RunConfig, run_batch
from rins_core.imu_model import ImuErrorModel, select_errors
from rins_core.schedule import builtin_scheme
from rins_core.trajectory import default_scenario
from rins_core.turntable import Turntable, mounting_matrix


def test_vehicle_rate_follows_the_truth_through_every_gimbal_step() -> None:
    # zha16 starts or stops a gimbal every 30 s, on a sample tick; the output ticks at 1 Hz
    # include every one of them. The reported rate is the interval mean of (t_k - dt, t_k]
    # with the gimbal angles at t_k; against the truth's instantaneous rate at t_k that
    # leaves |w'_sway| dt / 2 + |w_gimbal| |w_sway| dt / 2: the Table 4 sway's angular
    # acceleration reaches 0.049 rad/s^2 (roll 3 deg at 7 s, pitch 5 deg at 12 s, heading
    # 0.5 deg at 8 s, all peaking together), so <= 2.4e-4 + 2.5e-5 rad/s at 100 Hz. Taking
    # the gimbal rate of the interval's end tick instead (the rate of the next interval)
    # is off by the whole 6 deg/s = 0.105 rad/s at a step.
    config = RunConfig(scenario=default_scenario(), turntable=Turntable(builtin_scheme('zha16')),
                       C_m_p=mounting_matrix('body_diagonal'), mount='body_diagonal',
                       errors=select_errors(ImuErrorModel(), 'none'), seed=1, rate_hz=100.0,
                       duration_s=180.0, output_every=100)
    outputs = []
    run_batch(config, on_chunk=outputs.append)
    nav = np.concatenate([o.nav_w_nb_b for o in outputs])
    true = np.concatenate([o.true_w_nb_b for o in outputs])
    worst = float(np.max(np.abs(nav - true)))
    assert worst < 3e-4, worst
