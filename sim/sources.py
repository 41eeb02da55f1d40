"""What drives a simulated IMU: a controller (:mod:`sim.control`) or a recorded trajectory
(:mod:`sim.trajectory`), read and checked before the scene is stepped, and the provenance they
add to truth.json's ``scene`` block (``control``, ``trajectory``)."""

from __future__ import annotations

from dataclasses import dataclass

import jax

from . import control as ctl
from . import trajectory as trj
from .scene import Scene
from .signals import TrueSignals

SIGNAL_KEY = 1_000_003
"""The true signals draw from ``fold_in(key(seed), SIGNAL_KEY)``, as :func:`sim.dataset.generate` does."""


@dataclass(frozen=True)
class Drive:
    control: ctl.Control | None = None
    trajectory: trj.Trajectory | None = None

    def default_duration(self) -> float | None:
        """A trajectory's span: the recording's length when none is given."""
        return None if self.trajectory is None else self.trajectory.span

    def default_n(self, freq: float) -> int | None:
        return None if self.trajectory is None else trj.samples_in(self.trajectory, freq)

    def check(self, scene: Scene) -> None:
        if self.control is not None:
            ctl.check(scene, self.control)

    def make(self, scene: Scene, freq: float, n: int, seed: int, progress: bool = False) -> tuple[TrueSignals, dict]:
        """The true signals and the provenance keys for truth.json's ``scene`` block."""
        key = jax.random.fold_in(jax.random.key(seed), SIGNAL_KEY)
        if self.trajectory is not None:
            tr = self.trajectory
            sig = trj.trajectory_signals(scene, tr, freq, n, progress)
            return sig, {
                "trajectory": {
                    "file": tr.source,
                    "sha256": tr.sha256,
                    "rows": int(tr.t.size),
                    "t0": float(tr.t[0]),
                    "span": tr.span,
                    "interpolant": f"B-spline of degree {trj.DEGREE} (not-a-knot), quaternion components normalised",
                },
                "control": {"kind": "trajectory"},
            }
        sig, info = ctl.controlled_signals(scene, freq, n, self.control, key, progress)
        return sig, {"control": info}


def prepare(
    control: str | None = None,
    trajectory: str | None = None,
    *,
    settle: float = 0.0,
    perturb: float | None = None,
    kp: float | None = None,
    kd: float | None = None,
) -> Drive | None:
    """Parse and read the driving inputs (files read and checked here, before any physics);
    ``None`` when nothing but today's default (random inputs, no settling) is asked."""
    if trajectory is not None and control is not None:
        raise ValueError("give either a trajectory or a control, not both (a trajectory moves the body itself)")
    if trajectory is not None:
        if settle:
            raise ValueError("settle applies to a controlled simulation, not to a trajectory")
        return Drive(trajectory=trj.read(trajectory))
    if control is None and not settle and perturb is None:
        return None
    settings = {"settle": float(settle)}
    if perturb is not None:
        settings["perturb"] = float(perturb)
    if kp is not None:
        settings["kp"] = float(kp)
    if kd is not None:
        settings["kd"] = float(kd)
    for name in ("kp", "kd"):
        if name in settings and not settings[name] >= 0:
            raise ValueError(f"{name} must be a number >= 0, got {settings[name]!r}")
    return Drive(control=ctl.parse(control or "random", **settings))
