"""The run's time plan (defect 1): every deltaT / writeInterval / endTime runs, ends
exactly at endTime, and writes exactly at the write times."""

from __future__ import annotations

import numpy as np
import pytest

from cfpd_foam.schedule import make_schedule


def _check(s, t0: float, end: float, dt: float, w: float) -> None:
    assert s.times[0] == t0 and s.times[-1] == end
    assert np.all(np.diff(s.times) > 0)
    # outputs at the write times, then at endTime
    np.testing.assert_allclose(s.times[:-1], t0 + w * np.arange(s.n_intervals), rtol=0,
                               atol=1e-12)
    assert end - s.times[-2] <= w * (1 + 1e-9)
    # the steps of each interval add up to it exactly; only the last one is shorter
    length = (s.n_steps - 1) * dt + s.last_dt
    np.testing.assert_allclose(length, np.diff(s.times), rtol=1e-12, atol=0)
    assert np.all(s.last_dt > 0) and np.all(s.last_dt <= dt)


@pytest.mark.parametrize("t0, end, dt, w, steps, n_out", [
    (0.0, 1.0, 3e-3, 0.01, 400, 101),     # 10 ms = 3 + 1/3 steps: 4 steps, last 1 ms
    (0.0, 1.0, 7e-3, 0.01, 200, 101),     # 2 steps, last 3 ms
    (0.0, 1.0, 1e-2, 0.014, 143, 73),     # 71 x 2 steps of 14 ms, then one of 6 ms
    (0.0, 1.0, 0.4, 0.4, 3, 4),           # 0.4, 0.8, then a 0.2 s step to 1.0
    (0.0, 1.0, 0.6, 0.6, 2, 3),           # 0.6, then 0.4 s to 1.0
    (0.0, 1.0, 1e-3, 0.01, 1000, 101),    # whole steps: 10 a interval
    (0.5, 1.5, 1e-3, 0.1, 1000, 11),      # from the injection time
])
def test_schedule_cases_of_the_issue(t0, end, dt, w, steps, n_out):
    s = make_schedule(t0, end, dt, w)
    _check(s, t0, end, dt, w)
    assert s.total_steps == steps and len(s.times) == n_out


def test_whole_steps_are_not_split_by_round_off():
    s = make_schedule(0.0, 3.0, 0.1, 0.3)   # 0.3 / 0.1 = 2.9999999999999996
    assert s.n_steps.tolist() == [3] * 10 and not any(s.shortened(k) for k in range(10))
    s = make_schedule(0.0, 1.0, 1e-3, 0.01)
    assert not any(s.shortened(k) for k in range(s.n_intervals))


def test_schedule_rejects_nonsense():
    with pytest.raises(ValueError, match="dt > 0"):
        make_schedule(0.0, 1.0, 0.0, 0.1)
    with pytest.raises(ValueError, match="endTime > t0"):
        make_schedule(1.0, 1.0, 0.1, 0.1)


def test_config_takes_its_steps_from_the_schedule(tmp_path):
    from cfpd_foam.config import load_config

    (tmp_path / "constant").mkdir()
    (tmp_path / "constant" / "transportProperties").write_text(
        "FoamFile { version 2.0; format ascii; class dictionary; object transportProperties; }"
        "\ntransportModel Newtonian;\nnu 1e-06;\n")
    cfg = load_config(tmp_path, {"deltaT": "3e-3", "endTime": "1", "writeInterval": "0.01",
                                 "gravity": "(0 0 0)"})
    assert cfg.n_steps == cfg.schedule.total_steps == 400
    assert cfg.write_every == 4
