r"""The Help & About tab: the application's model cards (formulas, conversions, units), as in its help
text (each card declared by its process in ``sim/imu_models``), plus how the app's downloads are derived.
Math is LaTeX between ``$$ ... $$`` (display) and
``\( ... \)`` (inline), typeset in the browser by the bundled KaTeX (app/static/katex, no network)."""

from __future__ import annotations


def intro() -> str:
    """The list of the registered processes (:data:`sim.imu_models.PROCESSES`), one line each."""
    from sim.imu_models import PROCESSES

    items = "\n".join(f"<li><b>{k} - {c.title}</b>: {c.summary}</li>" for k, c in PROCESSES.items())
    return (
        "\n<h3>Model Components and Process Details</h3>\n"
        "<p>These are the stochastic processes available in the model selection panel.</p>\n"
        f"<ul>\n{items}\n</ul>\n"
    )


def cards() -> dict[str, tuple[str, str]]:
    """Each registered process's help card, ``{kind: (title, body)}``: the card is declared by the
    process itself (``help_card``), next to the formulas it describes."""
    from sim.imu_models import PROCESSES

    return {k: (c.card_title(), c.help_card) for k, c in PROCESSES.items()}


ABOUT = r"""
<h3>Help &amp; About</h3>
<p>This application helps you model stochastic sensor noise from Inertial Measurement Unit time series using the
Generalized Method of Wavelet Moments.</p>
<p>The workflow is: inspect the wavelet variance, select candidate processes, fit the model, and compare raw estimated
parameters with frequency-aware transformed parameters for Kalman-filter usage.</p>
<h4>How to use</h4>
<ol>
<li>Select a dataset (library or custom).</li>
<li>Choose a sensor channel and the model components (the boxes under Model).</li>
<li>Click “Fit Model” to estimate the selected model.</li>
<li>Review the Summary tab (left: estimated parameters, right: transformed Kalman-filter parameters).</li>
</ol>
<h4>Datasets</h4>
<ul>
<li><b>Library</b>: the synthetic IMU grades of <code>sim/library/</code> on the static bench, simulated on demand at the
length asked (the grade's full length, 2 to 6 hours, is one field away) and kept in <code>~/.cache/gmwm/datasets</code>
(<code>$GMWM_APP_DATA</code>); the same files as <code>gmwm datasets generate NAME --duration S</code>.</li>
<li><b>Dataset folder</b>: any folder with <code>truth.json</code> and <code>imu.csv</code> or <code>imu.npz</code>
(<code>gmwm simulate</code>, <code>gmwm datasets generate</code>); the sampling frequency comes from its metadata.</li>
<li><b>Upload</b>: a CSV or text file; choose the separator and whether it has a header, check the 5-row preview,
pick the column and give the frequency. A cell that is not a finite number is reported with its row, never dropped.</li>
</ul>
<h4>Downloads of the Summary tab</h4>
<ul>
<li><b>KF table (CSV)</b>: term, parameter, value (full precision), unit (and the interval bounds when asked).</li>
<li><b>JSON</b>: the object of <code>gmwm fit --json</code> on the same data, with intervals when asked.</li>
<li><b>Kalibr imu.yaml</b>, from the latest fit of a gyroscope channel and of an accelerometer channel (the sensor is
read from the channel's name, <code>gyro*</code>/<code>acc*</code>, or chosen in the sidebar):
<ul>
<li><code>gyroscope_noise_density</code>, <code>accelerometer_noise_density</code> = the WN \(\sqrt{q}\) of the KF
table, \([\diamond/\sqrt{\mathrm{Hz}}]\) (rad/s/√Hz and m/s²/√Hz for SI data).</li>
<li><code>gyroscope_random_walk</code>, <code>accelerometer_random_walk</code> = the RW \(\sqrt{q}\) of the KF table,
\([\diamond/\sqrt{\mathrm{s}}] = [\diamond/(\mathrm{s}\sqrt{\mathrm{Hz}})]\) (rad/s²/√Hz and m/s³/√Hz). A model
without RW uses the \(\sqrt{q}\) of its GM term of longest \(\tau\): over scales well below \(\tau\) a Gauss-Markov
process grows like a random walk of the same \(q\); the file says so in a comment.</li>
<li><code>update_rate</code> = the sampling frequency \(f\) [Hz] of the fit.</li>
<li>A sensor not fitted yet is written as <code>null</code>. Kalibr users often inflate these values for
unmodelled effects; the file gives the estimates as they are.</li>
</ul></li>
</ul>
<h4>Credits</h4>
<p>Built on the testbed's estimator (<code>estimator/</code>: Haar wavelet variance, GMWM fit, intervals) and datasets
(<code>sim/</code>). The same workflow is available from the command line: <code>gmwm wv</code>, <code>gmwm fit</code>,
<code>gmwm select</code>, <code>gmwm datasets</code>. Math typeset by KaTeX (MIT licence), bundled.</p>
"""
