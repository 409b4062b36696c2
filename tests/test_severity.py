"""The severity of a damper failure (issue 27): a damper wearing out slowly, 0 -> 60 % over
20 minutes at a constant speed, run by `bogie simulate --failure 2:0→0.6@60..1260` (the
master changes BogieTrack's tunable damper2_failure along the ramp), with CccDetector's
alarm_degree = 0.3: the estimate follows the truth, the alarm rises when the truth
crosses 0.3, and degree_rate gives the wear rate."""

import numpy as np
import pytest

from test_master import simulate

T0, T1, DEG = 60.0, 1260.0, 0.6
RATE = DEG / (T1 - T0) * 3600  # per hour


@pytest.fixture(scope="module")
def wear(tmp_path_factory, det_fmu):
    rows, out, stdout = simulate(tmp_path_factory.mktemp("wear"), "--speed", 120, "--failure", f"2:0→{DEG}@{T0:g}..{T1:g}",
                                 "--duration", 1500, "--set", "detector.alarm_degree=0.3", "--output-interval", 0.5)
    t = rows["time"]
    truth = np.clip((t - T0) / (T1 - T0), 0, 1) * DEG
    return rows, t, truth, stdout


def test_the_estimate_follows_a_wearing_damper_within_0_08(wear):
    """After the ramp's first 2 minutes, |degree2 - truth| <= 0.08 to the end; the healthy
    axle-1 damper stays below 0.15."""
    rows, t, truth, _ = wear
    after = t >= T0 + 120
    err = np.abs(rows["detector.degree2"][after] - truth[after])
    print(f"largest error {err.max():.3f}, axle 1 at most {rows['detector.degree1'][after].max():.3f}")
    assert err.max() <= 0.08
    assert rows["detector.degree1"][after].max() < 0.15


def test_the_degree_alarm_rises_within_60_s_of_the_truth_crossing_it(wear):
    """alarm_degree = 0.3: no fault while the truth is below 0.3 - 0.08; fault (axle 2)
    within 60 s after the truth crosses 0.3 (at 660 s), and on to the end."""
    rows, t, truth, stdout = wear
    fault = rows["detector.fault"] > 0
    crossing = T0 + 0.3 / DEG * (T1 - T0)
    first = t[np.argmax(fault)]
    print(f"alarm at {first} s, the truth crosses 0.3 at {crossing} s")
    assert not fault[truth < 0.22].any()
    assert crossing - 30 <= first <= crossing + 60
    assert fault[t >= crossing + 60].all() and (rows["detector.suspect_axle"][t >= crossing + 60] == 2).all()
    assert "axle 2 wearing 0 → 60 % from 60 s to 1260 s" in stdout


def test_degree_rate_is_within_20_percent_of_the_wear_rate(wear):
    """degree_rate over the second half of the ramp within 20 % of 1.8 per hour."""
    rows, t, _, _ = wear
    late = (t >= T0 + 600) & (t <= T1)
    rate = rows["detector.degree_rate"][late]
    print(f"degree_rate {rate.min():.2f} .. {rate.max():.2f} per hour (true {RATE:.2f})")
    assert np.all(np.abs(rate / RATE - 1) <= 0.2)


def test_without_alarm_degree_the_alarm_is_the_scores_and_earlier(wear, tmp_path):
    """alarm_degree = 0 (the default): the scores' alarm, which rises well before the
    truth reaches 0.3 (the tables of the study hold)."""
    rows, *_ = simulate(tmp_path, "--speed", 120, "--failure", f"2:0→{DEG}@{T0:g}..{T1:g}", "--duration", 700,
                        "--output-interval", 0.5)
    t = rows["time"]
    first = t[np.argmax(rows["detector.fault"] > 0)]
    print(f"scores' alarm at {first} s")
    assert rows["detector.fault"].any() and first < T0 + 0.3 / DEG * (T1 - T0) - 60


@pytest.mark.parametrize("axle, degree", [(2, 0.7), (1, 0.3)])
def test_a_failure_mid_run_is_read_after_it_not_mixed_with_before(tmp_path, det_fmu, axle, degree):
    """A damper failing at once at 30 s (137 km/h, 60 s): the mean of the windows starts
    again at the jump and once more when the windows that straddle it have passed, so the
    final degree is the new state's (within 0.05), not a mix with the healthy windows
    before; the other axle reads below 0.1."""
    rows, _, stdout = simulate(tmp_path, "--speed", 137, "--failure", f"{axle}:{degree}@30", "--duration", 60)
    got = rows[f"detector.degree{axle}"][-1]
    other = rows[f"detector.degree{3 - axle}"][-1]
    print(stdout.strip().splitlines()[-3:])
    assert abs(got - degree) <= 0.05 and other < 0.1, (got, other)
