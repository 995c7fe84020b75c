"""C3D motion-capture files (issue 31, item 3), written here with the same library (ezc3d) and
read as a user reads them: one marker per person, the movement direction, units and rate from the
file, missing samples (negative residuals) as gaps."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import assert_one_line_error
from hkbproof.data.c3d import principal_coordinate, read_c3d
from hkbproof.data.recordings import from_samples
from hkbproof.errors import InputError
from hkbproof.simulation.metrics import sync_metrics

RATE = 120.0
DIRECTION = np.array([0.6, 0.8, 0.0])  # each marker swings along this line in the x-y plane


def _truth(frames: int = 2400) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(frames) / RATE
    return t, np.column_stack([120 * np.sin(2 * np.pi * 0.6 * t), 100 * np.sin(2 * np.pi * 0.6 * t - 0.9),
                               90 * np.sin(2 * np.pi * 0.55 * t + 2.0)])


def _write(path, positions: np.ndarray, labels=("anna_head", "ben_head", "cleo_head"), missing=(), first=0,
           with_points=True) -> None:  # type: ignore[no-untyped-def]
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [RATE]
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    if not with_points:
        c["parameters"]["ANALOG"]["RATE"]["value"] = [RATE]
        c["parameters"]["ANALOG"]["LABELS"]["value"] = ("emg",)
        c["data"]["points"] = np.zeros((4, 0, positions.shape[0]))
        c["data"]["analogs"] = np.zeros((1, 1, positions.shape[0]))
        c.write(str(path))
        return
    n, frames = positions.shape[1], positions.shape[0]
    rng = np.random.default_rng(0)
    pts = np.ones((4, n, frames))
    for k in range(n):
        pts[:3, k, :] = (np.array([400.0 * k, 50.0, 1000.0])[:, None] + DIRECTION[:, None] * positions[:, k]
                         + 0.3 * rng.standard_normal((3, frames)))
    res = np.zeros((1, n, frames))
    for k, f in missing:
        res[0, k, f] = -1.0
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
    c["header"]["points"]["first_frame"] = first
    c["data"]["points"] = pts
    c["data"]["meta_points"]["residuals"] = res
    c.write(str(path))


def test_every_marker_along_its_principal_component_gives_the_metrics_of_the_truth(tmp_path) -> None:
    t, x = _truth()
    _write(tmp_path / "trio.c3d", x)
    rec = read_c3d(tmp_path / "trio.c3d")
    assert rec.names == ("anna_head", "ben_head", "cleo_head") and rec.units == "mm"
    assert rec.dt == pytest.approx(1 / RATE) and rec.t.size == t.size
    for k in range(3):  # pc1 recovers the swing up to the noise (oriented: largest component positive)
        assert np.corrcoef(rec.positions[:, k], x[:, k])[0, 1] > 0.9999
    truth = sync_metrics(x)
    got = sync_metrics(np.asarray(rec.positions))
    assert got.rho_g_mean == pytest.approx(truth.rho_g_mean, abs=1e-3)
    assert any("C3D at 120 Hz" in h and "first principal component" in h for h in rec.history)


def test_markers_pick_the_people_and_axis_a_coordinate(tmp_path) -> None:
    _, x = _truth()
    _write(tmp_path / "trio.c3d", x)
    rec = read_c3d(tmp_path / "trio.c3d", markers=("cleo_head", "anna_head"), axis="y")
    assert rec.names == ("cleo_head", "anna_head")
    np.testing.assert_allclose(rec.positions[:, 1], 50 + 0.8 * x[:, 0], atol=2.0)  # y = 50 + 0.8 s + noise


def test_principal_coordinate_orientation_is_fixed() -> None:
    s = np.sin(np.linspace(0, 20, 500))
    path = np.column_stack([-0.6 * s, -0.8 * s, np.zeros_like(s)])
    np.testing.assert_allclose(principal_coordinate(path), -(s - s.mean()), atol=1e-12)  # along +(0.6, 0.8, 0)


def test_missing_samples_are_gaps_refused_or_resampled(tmp_path) -> None:
    _, x = _truth()
    _write(tmp_path / "holes.c3d", x, missing=[(1, 500), (1, 501)], first=10)
    with pytest.raises(InputError, match=r"holes\.c3d: frame 512: 2 samples are missing.*`resample_hz` = 120"):
        read_c3d(tmp_path / "holes.c3d")
    rec = read_c3d(tmp_path / "holes.c3d", resample_hz=RATE)
    assert rec.t.size == x.shape[0] and rec.t[0] == pytest.approx(10 / RATE)
    assert any("2 frames with a missing marker dropped" in h for h in rec.history)
    assert any("cubic spline" in h for h in rec.history)


@pytest.mark.parametrize(("kwargs", "fragment"), [({"markers": ("anna_head", "zoe")}, "'zoe' is not a marker"),
                                                  ({"axis": "w"}, "`axis` 'w'")])
def test_bad_marker_choices_are_input_errors(tmp_path, kwargs, fragment) -> None:  # type: ignore[no-untyped-def]
    _, x = _truth(240)
    _write(tmp_path / "trio.c3d", x)
    with pytest.raises(InputError, match=fragment):
        read_c3d(tmp_path / "trio.c3d", **kwargs)


def test_the_cli_reads_c3d_and_says_what_is_wrong_in_one_line(run_cli, tmp_path) -> None:  # type: ignore[no-untyped-def]
    _, x = _truth()
    _write(tmp_path / "trio.c3d", x)
    d = run_cli("metrics", str(tmp_path / "trio.c3d"), "--markers", "anna_head,ben_head", "--format", "json").json()
    assert d["names"] == ["anna_head", "ben_head"] and d["units"] == "mm" and d["pairs"][0]["a"] == "anna_head"
    assert d["pairs"][0]["mean_deg"] == pytest.approx(np.degrees(0.9), abs=2.0)  # ben lags anna by 0.9 rad
    assert_one_line_error(run_cli("metrics", str(tmp_path / "trio.c3d"), "--markers", "anna_head,zoe"),
                          "'zoe' is not a marker of the file (markers: anna_head, ben_head, cleo_head)")
    _write(tmp_path / "emg.c3d", x, with_points=False)
    assert_one_line_error(run_cli("metrics", str(tmp_path / "emg.c3d")), "emg.c3d: the file holds no marker points")
    (tmp_path / "text.c3d").write_text("not a c3d file")
    assert_one_line_error(run_cli("metrics", str(tmp_path / "text.c3d")), "text.c3d: not a readable C3D file")
    assert_one_line_error(run_cli("metrics", str(tmp_path / "trio.c3d"), "--axis", "q"), "--axis")
    csv = tmp_path / "r.csv"
    csv.write_text("time,a,b\n" + "\n".join(f"{k / 100},{np.sin(k / 30)},{np.cos(k / 31)}" for k in range(400)))
    assert_one_line_error(run_cli("metrics", str(csv), "--markers", "a"), "--markers and --axis are for C3D files")


def test_fit_reads_c3d_too(run_cli, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from hkbproof.fit.synthetic import synthetic_samples, true_network

    net = true_network("psc")
    t, x = synthetic_samples(net, T=40.0, rate=RATE, noise=0.0, jitter=0.0, seed=1)
    _write(tmp_path / "six.c3d", 100 * x, labels=tuple(f"p{k}" for k in range(1, 7)))
    res = run_cli("fit", str(tmp_path / "six.c3d"), "--no-certify", "--format", "json")
    assert res.returncode == 0, res.stderr
    assert [n["id"] for n in res.json()["nodes"]] == [f"p{k}" for k in range(1, 7)]
    assert from_samples(t, x, tuple(f"p{k}" for k in range(1, 7))).N == 6
