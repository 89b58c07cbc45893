"""
Error-free end to end (docs/design.md section 5, step 2): the Table 4 ship on a zha16 turntable,
every sensor error off, through the batch pipeline the product runs (truth generator,
error injector set to none, strapdown with the gimbal rate steps, rotation compensation).

With no sensor error, the remaining error is the numerical error of truth generation plus
navigation. The truth is analytic kinematics with Gauss-Legendre quadrature; the navigator
is a rotation-vector / previous-sample coning and sculling integrator, so nothing here is
the exact inverse of anything else.
"""

import copy

import numpy as np
import pytest

from rins_core import schedule
from rins_core.batch import RunConfig, RunResult, run_batch
from rins_core.imu_model import ImuErrorModel
from rins_core.trajectory import default_scenario
from rins_core.turntable import Turntable, mounting_matrix
from rins_core.units import ARCSEC


def error_free(mount: str, *, hours: float, acceleration_deg_per_s2: float | None = None
               ) -> RunResult:
    doc = copy.deepcopy(schedule.BUILTIN_SCHEMES['zha16'])
    if acceleration_deg_per_s2 is not None:
        doc['defaults']['acceleration_deg_per_s2'] = acceleration_deg_per_s2
    return run_batch(RunConfig(
        scenario=default_scenario(), turntable=Turntable(schedule.scheme_from_mapping(doc)),
        C_m_p=mounting_matrix(mount), mount=mount, errors=ImuErrorModel(), seed=1,
        rate_hz=100.0, duration_s=hours * 3600.0, output_every=100))


def worst(result: RunResult) -> tuple[float, float]:
    e = result.errors
    position_nmi = max(np.max(np.abs(e.lat_nmi)), np.max(np.abs(e.lon_nmi)))
    return float(position_nmi), float(np.max(np.abs(e.heading)) / ARCSEC)


@pytest.mark.parametrize('mount', ['traditional', 'body_diagonal'])
def test_error_free_two_hours_ideal_profile(mount: str) -> None:
    position_nmi, heading_arcsec = worst(error_free(mount, hours=2.0))
    # Measured 4.7e-7 nmi and 1.1e-5 arcsec on both mountings. The known ways to get this
    # wrong cost far more: the gimbal rate steps not restated, 4.2e-3 nmi; two-sample
    # instead of three-sample coning (its dt^4 term rectified by the sway, see
    # rins_core.strapdown), 2.8e-5 nmi and 5e-4 arcsec. 2e-6 nmi (tighter than the 1e-5
    # of the verification target) and 1e-4 arcsec sit a factor 4 and 9 above the
    # measurement and a factor 14 and 5 below the nearer of those.
    assert position_nmi < 2e-6
    assert heading_arcsec < 1e-4


def test_error_free_two_hours_finite_acceleration() -> None:
    # 6 deg/s^2: rates are continuous, no step is restated; measured 3.2e-6 nmi and
    # 1.5e-4 arcsec, more than the ideal profile: the rate's slope steps where the ramps
    # begin and end, which the corrections' quadratic fit straddles (left as it is: a
    # slope step could be restated like a rate step).
    position_nmi, heading_arcsec = worst(error_free('body_diagonal', hours=2.0,
                                                    acceleration_deg_per_s2=6.0))
    assert position_nmi < 1e-5
    assert heading_arcsec < 1e-3
