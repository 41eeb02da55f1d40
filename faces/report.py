"""Plain-text tables for the terminal."""

from __future__ import annotations


def table(headers: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    line = "  ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(out)


def kf_rows(model, freq: float, unit: str) -> list[list[str]]:
    rows = []
    for comp, kf in zip(model.components, model.to_continuous(freq), strict=True):
        est = ", ".join(f"{k}={float(v):.6g}" for k, v in comp.params.items())
        for name, value in kf.items():
            rows.append([comp.kind, est, name, f"{float(value):.6g}", comp.kf_units[name].replace("◇", unit)])
            est = ""
    return rows


def run_default(n: int, seed: int) -> int:
    """The main job on the embedded default scene: the static bench carrying the default IMU.
    Simulate its true signals and the known noise; for one gyro and one accelerometer channel print
    the KF table, the theoretical wavelet variance beside the empirical one, then the GMWM fit
    beside the truth, with each estimate's 95% interval and, from the Cramér-Rao bound, the
    parameters this recording cannot identify (:mod:`faces.run_table`)."""
    import jax
    import jax.numpy as jnp

    from estimator import wavelet_variance
    from estimator.gmwm import fit
    from faces.fit_cmd import enable_compile_cache
    from sim import default_imu as imu
    from sim.noise import draw_noise
    from sim.scene import DEFAULT_SCENE, load_scene
    from sim.signals import CHANNELS, true_signals

    enable_compile_cache()
    freq = imu.DEFAULT_FREQ
    spec = imu.default_spec()
    scene = load_scene(DEFAULT_SCENE)
    signals = true_signals(scene, freq, n)
    noise = draw_noise(spec, freq, n, jax.random.key(seed))
    print(
        f"scene {scene.name} ({scene.description}): {signals.path} path, {n} samples at {freq:g} Hz; "
        f"true signal {', '.join(f'{c}={v:g}' for c, v in zip(CHANNELS, signals.values[0, 0], strict=True))}"
    )
    for name in ("gyro_x", "accel_z"):
        c = CHANNELS.index(name)
        x = jnp.asarray(signals.of(0)[:, c]) + noise[c]
        channel = spec.channel(name)
        model = channel.noise_model(freq)
        unit = channel.unit
        wv = wavelet_variance(x)
        theory = model.theoretical_wv(wv.scales)
        print(f"\n== {name}: {model.spec} at {freq:g} Hz, N = {n} ==")
        print(table(["term", "discrete", "KF", "value", "unit"], kf_rows(model, freq, unit)))
        print()
        rows = [
            [
                f"{int(t)}",
                f"{float(t) / freq:.4g}",
                f"{float(th):.5e}",
                f"{float(e):.5e}",
                f"[{float(lo):.4e}, {float(hi):.4e}]",
                "yes" if lo <= th <= hi else "no",
            ]
            for t, th, e, lo, hi in zip(wv.scales, theory, wv.nu2, wv.ci_low, wv.ci_high, strict=True)
        ]
        print(table(["tau", "tau [s]", "theoretical nu2", "empirical nu2", "95% CI", "in CI"], rows))
        inside = float(jnp.mean((wv.ci_low <= theory) & (theory <= wv.ci_high)))
        print(f"theoretical WV inside the empirical 95% CI at {inside:.0%} of {wv.scales.size} scales")
        res = fit(wv, model.spec, freq)
        print(
            f"\nGMWM fit of {model.spec}: objective {float(res.objective):.3f} on {res.dof} dof, "
            f"p-value {float(res.p_value):.3g}, {'converged' if bool(res.converged) else 'NOT converged'}"
        )
        from faces.run_table import HEADERS, fit_rows

        rows, notes = fit_rows(res, model, freq, n, unit)
        print(table(HEADERS, rows))
        for note in notes:
            print(note)
    return 0
