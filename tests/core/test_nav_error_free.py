"""
Error-free end to end (DESIGN section 5, step 2): the Table 4 ship on a zha16 turntable,
every sensor error off, through the batch pipeline the product runs (truth generator,
error injector set to none, strapdown with rate-step flags, rotation compensation).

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
    # Measured 1.7e-5 nmi and 4.9e-4 arcsec: what remains is the coning inside the samples
    # flagged as rate steps (<= 5e-10 rad each, 64 per cycle); 3e-5 nmi and 2e-3 arcsec
    # leave a factor 2 to 4 for that, while one unflagged step (4e-8 rad) would exceed both.
    assert position_nmi < 3e-5
    assert heading_arcsec < 2e-3


def test_error_free_two_hours_finite_acceleration() -> None:
    # 6 deg/s^2: rates are continuous, nothing is flagged; measured 1.8e-6 nmi, 1.8e-4 arcsec.
    position_nmi, heading_arcsec = worst(error_free('body_diagonal', hours=2.0,
                                                    acceleration_deg_per_s2=6.0))
    assert position_nmi < 5e-6
    assert heading_arcsec < 1e-3
