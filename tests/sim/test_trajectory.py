"""Trajectory-driven IMU: closed forms through MuJoCo to 1e-6 relative, and refused bad input."""

import numpy as np
import pytest

from sim import trajectory as T
from sim.scene import load_scene

G = 9.81
FREQ = 100.0


def _quat(axis, angle):
    n = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.column_stack([np.cos(angle / 2), np.sin(angle / 2)[:, None] * n])


def _rot(axis, angle):
    n = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _rel_err(got, want, ts):
    """Largest relative error of the gyro and of the accelerometer vectors, from 1 s after the
    first row to 1 s before the last."""
    mid = (ts > 1.0) & (ts < ts[-1] - 1.0)
    out = []
    for sl in (slice(0, 3), slice(3, 6)):
        err = np.linalg.norm(got[:, sl] - want[:, sl], axis=1) / np.linalg.norm(want[:, sl], axis=1)
        out.append(err[mid].max())
    return out


def _run(scene, t, p, q):
    tr = T.check(t, p, q)
    n = T.samples_in(tr, FREQ)
    sig = T.trajectory_signals(scene, tr, FREQ, n)
    return sig.values[0], np.arange(n) / FREQ


def test_circle_at_constant_speed_with_constant_yaw_rate():
    # p = R (cos W t, sin W t, h), yaw = r t: gyro (0, 0, r); a = -W^2 R (cos W t, sin W t, 0) in the
    # world, i.e. -W^2 R (cos (W - r) t, sin (W - r) t, 0) in the body, plus g up.
    radius, w, r = 2.0, 0.7, 0.3
    t = np.arange(0.0, 20.0 + 1e-9, 0.02)  # 50 Hz rows, sampled at 100 Hz
    p = np.column_stack([radius * np.cos(w * t), radius * np.sin(w * t), np.full_like(t, 1.0)])
    got, ts = _run(load_scene(T.rig_spec()), t, p, _quat([0, 0, 1], r * t))
    ph = (w - r) * ts
    want = np.column_stack(
        [0 * ts, 0 * ts, r + 0 * ts, -(w**2) * radius * np.cos(ph), -(w**2) * radius * np.sin(ph), G + 0 * ts]
    )
    eg, ea = _rel_err(got, want, ts)
    assert eg < 1e-6 and ea < 1e-6


def test_pure_rotation_about_an_offset_axis_has_the_centripetal_term():
    # The body turns about a fixed tilted axis n through its origin at rate W; the IMU sits at r
    # from the origin: gyro W n, accel w x (w x r) + R^T (0, 0, g). The centripetal term is 2 % of g.
    off = np.array([0.1, -0.05, 0.03])
    axis = np.array([0.3, -0.2, 1.0])
    axis /= np.linalg.norm(axis)
    w = 1.5
    t = np.arange(0.0, 20.0 + 1e-9, 0.01)
    got, ts = _run(load_scene(T.rig_spec(off)), t, np.tile([0.5, 0.2, 1.0], (t.size, 1)), _quat(axis, w * t))
    om = w * axis
    want = np.array([np.r_[om, np.cross(om, np.cross(om, off)) + _rot(axis, w * s).T @ [0, 0, G]] for s in ts])
    eg, ea = _rel_err(got, want, ts)
    assert eg < 1e-6 and ea < 1e-6
    # Without the offset the centripetal term vanishes: the site offset is MuJoCo's, not ignored.
    assert np.abs(want[:, 3:] - np.array([_rot(axis, w * s).T @ [0, 0, G] for s in ts])).max() > 0.1


def test_oscillating_rotation_has_the_euler_term():
    # theta(t) = A sin(v t) about a fixed axis: w = theta' n, dw/dt = theta'' n, so the site reads
    # dw x r + w x (w x r) + R^T g: the interpolant's second derivative of the orientation is used.
    off = np.array([0.2, 0.0, 0.0])
    axis = np.array([0.0, 0.0, 1.0])
    amp, nu = 0.8, 2.0
    t = np.arange(0.0, 12.0 + 1e-9, 0.005)
    got, ts = _run(load_scene(T.rig_spec(off)), t, np.zeros((t.size, 3)), _quat(axis, amp * np.sin(nu * t)))
    th1, th2 = amp * nu * np.cos(nu * ts), -amp * nu**2 * np.sin(nu * ts)
    want = np.array(
        [
            np.r_[d * axis, np.cross(dd * axis, off) + np.cross(d * axis, np.cross(d * axis, off)) + [0, 0, G]]
            for d, dd in zip(th1, th2, strict=True)
        ]
    )
    mid = (ts > 1.0) & (ts < ts[-1] - 1.0) & (np.abs(th1) > 0.1)  # relative gyro error where the rate is not ~0
    assert np.max(np.abs(got[mid, :3] - want[mid, :3]) / np.linalg.norm(want[mid, :3], axis=1)[:, None]) < 1e-6
    assert _rel_err(got, want, ts)[1] < 1e-6


def test_sign_flips_of_the_quaternion_are_the_same_rotation():
    t = np.arange(0.0, 10.0 + 1e-9, 0.01)
    q = _quat([0, 0, 1], 0.5 * t)
    q[::7] *= -1  # a recorder that does not keep the hemisphere
    got, ts = _run(load_scene(T.rig_spec()), t, np.zeros((t.size, 3)), q)
    assert np.abs(got[(ts > 1) & (ts < 9), 2] - 0.5).max() < 1e-8


def _write(path, rows, header="t,x,y,z,qw,qx,qy,qz"):
    path.write_text(header + "\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n")
    return path


def _rows(n=20, dt=0.1):
    return [[k * dt, 0, 0, 1, 1, 0, 0, 0] for k in range(n)]


def test_bad_trajectories(tmp_path):
    good = T.read(_write(tmp_path / "ok.csv", _rows()))
    assert good.span == pytest.approx(1.9) and len(good.sha256) == 64
    r = _rows()
    r[5][0] = r[4][0]
    with pytest.raises(ValueError, match=r"t must increase strictly; row 6 has t = 0.4"):
        T.read(_write(tmp_path / "a.csv", r))
    r = _rows()
    r[3][4] = 1.1
    with pytest.raises(ValueError, match=r"row 4's quaternion has norm 1.1; expected a unit quaternion"):
        T.read(_write(tmp_path / "b.csv", r))
    r = _rows()
    r[2][6] = float("nan")
    with pytest.raises(ValueError, match=r"row 3 has qy = nan; every value must be finite"):
        T.read(_write(tmp_path / "c.csv", r))
    r = _rows()
    for row in r[10:]:
        row[0] += 5.0
    with pytest.raises(ValueError, match=r"a gap of 5.1 s between rows 10 and 11"):
        T.read(_write(tmp_path / "d.csv", r))
    with pytest.raises(ValueError, match=r"5 rows; a quintic interpolant needs at least 6"):
        T.read(_write(tmp_path / "e.csv", _rows(5)))
    with pytest.raises(ValueError, match=r"no column 'qz'"):
        T.read(_write(tmp_path / "f.csv", [r[:7] for r in _rows()], header="t,x,y,z,qw,qx,qy"))
    with pytest.raises(ValueError, match=r"row 1, column x: 'abc' is not a number"):
        (tmp_path / "g.csv").write_text("t,x,y,z,qw,qx,qy,qz\n0,abc,0,0,1,0,0,0\n")
        T.read(tmp_path / "g.csv")
    with pytest.raises(ValueError, match="does not exist"):
        T.read(tmp_path / "nope.csv")


def test_a_scene_without_a_free_body_is_refused():
    tr = T.check(np.arange(10.0), np.zeros((10, 3)), np.tile([1.0, 0, 0, 0], (10, 1)))
    with pytest.raises(ValueError, match="no free joint"):
        T.trajectory_signals(load_scene("pendulum"), tr, 10.0, 5)
    with pytest.raises(ValueError, match=r"spans 9 s, 91 samples at 10 Hz; 200 samples"):
        T.trajectory_signals(load_scene(T.rig_spec()), tr, 10.0, 200)


def test_the_specific_force_error_falls_as_h_to_the_fourth():
    # The documented bound |f'' - s''| <= C h^4 max|f^(6)|: halving the row spacing of a fast
    # circle (W = 3 rad/s, h W = 0.15 and 0.075) divides the accelerometer's error by about 2^4.
    radius, w = 1.0, 3.0
    errs = []
    for h in (0.05, 0.025):
        t = np.arange(0.0, 12.0 + 1e-9, h)
        p = np.column_stack([radius * np.cos(w * t), radius * np.sin(w * t), 0 * t])
        q = np.tile([1.0, 0, 0, 0], (t.size, 1))
        got, ts = _run(load_scene(T.rig_spec()), t, p, q)
        want = np.column_stack([-(w**2) * radius * np.cos(w * ts), -(w**2) * radius * np.sin(w * ts), G + 0 * ts])
        mid = (ts > 2.0) & (ts < ts[-1] - 2.0)
        errs.append(np.abs(got[mid, 3:] - want[mid]).max())
    order = np.log2(errs[0] / errs[1])
    assert 3.5 < order < 4.5, (errs, order)
