"""sysid on the MuJoCo Go2: the identified fast plant tracks like the physical one."""

from __future__ import annotations

import pytest

from cenav.embodiments.go2_mujoco import GO2_INSTALL, go2_unavailable_reason

_REASON = go2_unavailable_reason()


@pytest.mark.slow
@pytest.mark.skipif(bool(_REASON), reason=_REASON or GO2_INSTALL)
def test_a_plant_identified_from_five_minutes_of_the_mujoco_go2_tracks_within_20_percent() -> None:
    from cenav.embodiments.go2_mujoco import Go2MujocoPlant
    from cenav.embodiments.profiles import get_profile
    from cenav.embodiments.sysid import identify, record_mujoco_log
    from cenav.embodiments.tracking import tracking_error

    log = record_mujoco_log("go2", duration=300.0, seed=1)  # <= 5 min of commands
    source = Go2MujocoPlant(num_envs=8)
    result = identify(log, "go2-identified", source.limits, source.radius,
                      base=get_profile("go2").controller)
    for before, after in zip(result.rms_before, result.rms_after, strict=True):
        assert after < before  # the fit explains part of every axis
    physical = tracking_error(source, seed=0).error_m
    identified = tracking_error(result.profile, num_trials=256, seed=0).error_m
    assert abs(identified - physical) <= 0.2 * physical, (identified, physical)
