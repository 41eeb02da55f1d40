"""``gmwm app``: the application's workflow as a local Shiny web app.

Dataset (library / dataset folder / upload, with a 5-row preview) -> wavelet variance (classic or
robust, with its CI band) -> model (WN, RW, GM x 1-5, DR, QN) -> "Fit Model" -> Summary (estimated
parameters left, KF table right, the fit over the empirical WV, goodness of fit, intervals, downloads)
-> Help & About (the model cards, typeset by the bundled KaTeX). Fits and library generation run in
worker threads (Shiny extended tasks), so the page stays responsive and shows their progress.
Every error reaches the page as a message; none as a stack trace.
"""

from __future__ import annotations

import asyncio
import os
import tempfile
import threading
import time
from pathlib import Path

from shiny import App, reactive, render, ui

from app import data, help, replicates, results

STATIC = Path(__file__).parent / "static"
TEST_FIT_DELAY_S = float(os.environ.get("GMWM_APP_TEST_FIT_DELAY_S") or 0)
"""Seconds each fit waits before it starts: only for the browser tests, which check that the page keeps
answering (another dataset, its preview) while a fit runs."""
_PLOT_LOCK = threading.Lock()  # pyplot's global state is shared by the page's plots and the fit worker's

KATEX_HEAD = ui.head_content(
    ui.tags.link(rel="stylesheet", href="gmwm-static/katex/katex.min.css"),
    # Shiny's page loads require.js: KaTeX's UMD bundles would then register as AMD modules instead of
    # globals, so define is hidden while they load and put back after.
    ui.tags.script("window.__gmwmDefine = window.define; window.define = undefined;"),
    ui.tags.script(src="gmwm-static/katex/katex.min.js"),
    ui.tags.script(src="gmwm-static/katex/contrib/auto-render.min.js"),
    ui.tags.script("window.define = window.__gmwmDefine;"),
    ui.tags.script("""
document.addEventListener("DOMContentLoaded", function () {
  renderMathInElement(document.getElementById("help-content"), {
    delimiters: [{left: "$$", right: "$$", display: true}, {left: "\\\\(", right: "\\\\)", display: false}],
    throwOnError: false
  });
  document.body.dataset.mathRendered = "1";
});
"""),
    ui.tags.style("""
#est-table td, #kf-table td { font-variant-numeric: tabular-nums; white-space: nowrap; }
#est-table, #kf-table { font-size: 0.9rem; }
.gmwm-msg { white-space: pre-wrap; }
#help-content .katex-display { overflow-x: auto; overflow-y: hidden; }
"""),
)


def _num(x: float) -> float | int:
    """600 rather than 600.0 in a numeric field."""
    return int(x) if float(x).is_integer() else x


def _grade_choices() -> dict[str, str]:
    return {g["name"]: f"{g['name']} ({g['freq']:g} Hz; gyro {g['gyro']}, accel {g['accel']})" for g in data.library()}


def build_ui():
    sidebar = ui.sidebar(
        ui.h5("Dataset"),
        ui.input_radio_buttons(
            "source",
            None,
            {"library": "Library", "folder": "Dataset folder", "upload": "Upload"},
            selected="library",
            inline=True,
        ),
        ui.panel_conditional(
            "input.source === 'library'",
            ui.input_select("lib_name", "Library dataset", _grade_choices(), selected="industrial-mems"),
            ui.input_numeric("lib_length", "Length [s] (simulated on demand)", _num(data.DEFAULT_LENGTH_S), min=1),
            ui.input_numeric("lib_seed", "Seed", 0, min=0, step=1),
        ),
        ui.panel_conditional(
            "input.source === 'folder'",
            ui.input_text(
                "folder_path",
                "Dataset folder (truth.json + imu.csv/npz); several separated by ';' are fitted jointly",
                placeholder="datasets/industrial-mems",
            ),
        ),
        ui.panel_conditional(
            "input.source === 'upload'",
            ui.input_file(
                "upload",
                "CSV or text file (several: replicates fitted jointly)",
                accept=[".csv", ".txt", ".dat", ".tsv"],
                multiple=True,
            ),
            ui.input_select(
                "sep", "Separator", {"comma": "comma", "semicolon": "semicolon", "tab": "tab", "whitespace": "whitespace"}
            ),
            ui.input_checkbox("header", "First row is a header", True),
        ),
        ui.input_select("column", "Sensor channel", []),
        ui.input_numeric("freq", "Sampling frequency [Hz]", None, min=0),
        ui.input_text("unit", "Signal unit ◇", "◇"),
        ui.input_checkbox("robust", "Robust wavelet variance (Tukey biweight)", False),
        ui.h5("Model"),
        ui.input_checkbox_group("terms", None, results.model_boxes(), inline=True),
        ui.input_numeric(
            "gm_count", f"Number of {'/'.join(results.repeatable()) or 'GM'} terms", 1, min=1, max=results.MAX_REPEAT, step=1
        ),
        ui.input_select("weighting", "Weighting", {"diag": "diagonal", "full": "full"}),
        ui.input_select(
            "ci",
            "Intervals",
            {"none": "none", "asymptotic": "asymptotic (delta method)", "bootstrap": "parametric bootstrap"},
        ),
        ui.panel_conditional("input.ci === 'bootstrap'", ui.input_numeric("B", "Bootstrap replications", 100, min=2)),
        ui.input_select("chain", "Signal chain (filter + decimation)", results.chain_choices()),
        ui.input_text("scales", "Scales JMIN:JMAX (blank: all)", ""),
        ui.input_select(
            "sensor",
            "Sensor (for imu.yaml)",
            {"auto": "from the channel name", "gyroscope": "gyroscope", "accelerometer": "accelerometer"},
        ),
        ui.input_action_button("fit", "Fit Model", class_="btn-primary"),
        ui.output_ui("fit_status"),
        width=300,
    )
    cards = [ui.card(ui.card_header(title), ui.HTML(body)) for title, body in help.cards().values()]
    return ui.page_sidebar(
        sidebar,
        KATEX_HEAD,
        ui.navset_card_tab(
            ui.nav_panel(
                "Data",
                ui.output_ui("data_msg"),
                ui.output_ui("data_info"),
                ui.h6("Preview (first 5 rows) based on selected separator and header."),
                ui.div(ui.output_ui("preview"), style="overflow-x: auto"),
                value="data",
            ),
            ui.nav_panel("Wavelet variance", ui.output_ui("wv_msg"), ui.output_image("wv_plot", height="auto"), value="wv"),
            ui.nav_panel("Summary", ui.output_ui("summary"), value="summary"),
            ui.nav_panel(
                "Help & About", ui.div(ui.HTML(help.intro()), *cards, ui.HTML(help.ABOUT), id="help-content"), value="help"
            ),
            id="tabs",
        ),
        title="GMWM: IMU noise modelling",
        window_title="gmwm app",
    )


def _msg(text: str, kind: str = "danger", id: str | None = None):
    return ui.div(text, class_=f"alert alert-{kind} gmwm-msg", role="alert", id=id)


def _error_text(err: BaseException) -> str:
    """What the page says about a failure: the message, never a traceback (an unexpected exception
    type is named so that it can be reported)."""
    if isinstance(err, ValueError | FileNotFoundError):
        return str(err)
    return f"{type(err).__name__}: {err}"


def _html_table(id: str, headers: list[str], rows: list[list[str]]):
    return ui.tags.table(
        ui.tags.thead(ui.tags.tr(*[ui.tags.th(h) for h in headers])),
        ui.tags.tbody(*[ui.tags.tr(*[ui.tags.td(c) for c in r]) for r in rows]),
        class_="table table-sm table-striped",
        id=id,
    )


def _plot_png(draw) -> str:
    fd, path = tempfile.mkstemp(prefix="gmwm-app-", suffix=".png")
    os.close(fd)
    with _PLOT_LOCK:
        draw(path)
    return path


def server(input, output, session):
    progress = {"stage": "", "t0": 0.0}  # written by the fit worker thread, read by the status poller
    fits_by_sensor: reactive.Value[dict] = reactive.Value({})
    last_fit: reactive.Value[dict | None] = reactive.Value(None)
    freq_from_meta = reactive.Value(False)

    @reactive.extended_task
    async def gen_task(name: str, length: float, seed: int):
        return await asyncio.to_thread(data.open_library, name, length, seed)

    @reactive.effect
    def _generate():
        if input.source() != "library":
            return
        length, seed = input.lib_length(), input.lib_seed()
        if length is None or seed is None:
            return
        gen_task.invoke(input.lib_name(), float(length), int(seed))

    @reactive.calc
    def sources():
        """(list of Sources or None, message or None): the dataset(s) as chosen in the sidebar; several
        folders or uploads are replicates, fitted jointly (app/replicates.py)."""
        kind = input.source()
        try:
            if kind == "library":
                st = gen_task.status()
                if st in ("initial", "running"):
                    return None, (
                        "info",
                        f"Simulating the library dataset {input.lib_name()} ({input.lib_length()} s)... (cached once done)",
                    )
                return [gen_task.result()], None
            if kind == "folder":
                if not input.folder_path().strip():
                    return None, ("info", "Give the path of a dataset folder.")
                return replicates.open_folders(input.folder_path()), None
            f = input.upload()
            if not f:
                return None, ("info", "Upload a CSV or text file.")
            return replicates.open_uploads(f, input.sep(), input.header()), None
        except Exception as err:  # noqa: BLE001 - every failure becomes a message on the page
            return None, ("danger", _error_text(err))

    @reactive.calc
    def source():
        """(Source or None, message or None): the (first) dataset, previewed and read for its WV."""
        srcs, msg = sources()
        return (None, msg) if srcs is None else (srcs[0], None)

    @reactive.effect
    def _on_source():
        src, _ = source()
        if src is None:
            return
        with reactive.isolate():
            current = input.column()
        selected = current if current in src.columns else src.default_column()
        ui.update_select("column", choices={c: c if src.header else f"column {c}" for c in src.columns}, selected=selected)
        # The frequency follows the metadata; one left over from another dataset's metadata is cleared
        # rather than silently applied to a file that has none. A frequency the user typed stays.
        if src.freq:
            ui.update_numeric("freq", value=src.freq)
        else:
            with reactive.isolate():
                if freq_from_meta():
                    session.send_input_message("freq", {"value": ""})
        freq_from_meta.set(bool(src.freq))
        ui.update_text("unit", value=src.units.get(selected, "◇"))

    @reactive.effect
    @reactive.event(input.column)
    def _on_column():
        src, _ = source()
        if src is not None and input.column() in src.units:
            ui.update_text("unit", value=src.units[input.column()])

    @reactive.calc
    def values():
        """(values or None, message or None) of the chosen column."""
        src, msg = source()
        if src is None:
            return None, msg
        col = input.column()
        if col not in src.columns:
            return None, ("info", "Choose a sensor channel.")
        try:
            return src.read(col, check=True), None  # the checks of gmwm fit (faces/checks.py)
        except Exception as err:  # noqa: BLE001
            return None, ("danger", _error_text(err))

    @render.ui
    def data_msg():
        src, msg = source()
        if msg is None:
            _, msg = values()
        return _msg(msg[1], msg[0], id="data-error" if msg[0] == "danger" else "data-info") if msg else None

    @render.ui
    def data_info():
        src, _ = source()
        vals, _ = values()
        if src is None:
            return None
        n = f"{len(vals)} samples" if vals is not None else "column not read"
        freq = f"{src.freq:g} Hz (from its metadata)" if src.freq else "not in the file: give it in the sidebar"
        return ui.p(
            ui.tags.b(src.label),
            f": {len(src.columns)} columns; channel {input.column()}: {n}; sampling frequency {freq}.",
            id="data-info-line",
        )

    @render.ui
    def preview():
        src, _ = source()
        if src is None:
            return None
        try:
            names, rows = data.source_preview(src)
        except Exception:  # noqa: BLE001 - the message is already shown by data_msg
            return None
        width = max([len(names)] + [len(r) for r in rows])
        names = names + [""] * (width - len(names))
        return _html_table("preview-table", names, [r + [""] * (width - len(r)) for r in rows])

    @reactive.calc
    def wv():
        vals, msg = values()
        if vals is None:
            return None, msg
        try:
            import jax.numpy as jnp

            from estimator import wavelet_variance

            return wavelet_variance(jnp.asarray(vals), robust=input.robust()), None
        except Exception as err:  # noqa: BLE001
            return None, ("danger", _error_text(err))

    @render.ui
    def wv_msg():
        w, msg = wv()
        if msg:
            return _msg(msg[1], msg[0])
        freq = input.freq()
        kind = f"robust (efficiency {w.eff:.2f})" if w.robust else "classic"
        return ui.p(
            f"Haar wavelet variance, {kind}, N = {w.n}, J = {w.levels} scales, 95% CI band"
            + ("" if freq else "; scales in samples until a sampling frequency is given")
            + ".",
            id="wv-info",
        )

    @render.image(delete_file=True)
    def wv_plot():
        from faces.plots import plot_wv

        w, _ = wv()
        if w is None:
            return None
        freq = input.freq() or None
        path = _plot_png(lambda p: plot_wv(w, p, freq=freq, title=f"{input.column()}"))
        return {"src": path, "width": "760px", "alt": "wavelet variance"}

    # ---- fitting ---------------------------------------------------------------------------------------------

    @reactive.effect
    def _chain_choices():
        src, _ = source()
        folder = None if src is None else src.path.parent
        with reactive.isolate():
            keep = input.chain()
        choices = results.chain_choices(folder)
        ui.update_select("chain", choices=choices, selected=keep if keep in choices else results.NO_CHAIN)

    def _fit_worker(
        vals, model, freq, robust, weighting, ci, B, file, column, unit, sensor, chain=None, scales=None, spec=None
    ):
        from faces.plots import plot_fit

        progress.update(stage="starting", t0=time.monotonic())
        if TEST_FIT_DELAY_S:  # the browser tests hold a fit open to see the page answer meanwhile
            progress["stage"] = "waiting ($GMWM_APP_TEST_FIT_DELAY_S)"
            time.sleep(TEST_FIT_DELAY_S)

        def stage(s):
            progress["stage"] = s

        if isinstance(vals, tuple):  # replicates: (the Sources,), one model fitted jointly
            result, obj = replicates.run_joint_fit(
                vals[0], column, model, freq, robust=robust, weighting=weighting, ci=ci, B=B, progress=stage
            )
            return obj, _plot_png(lambda p: replicates.plot_joint(result, obj, p)), unit, sensor
        result, obj = results.run_fit(
            vals,
            model,
            freq,
            robust=robust,
            weighting=weighting,
            ci=ci,
            B=B,
            file=file,
            column=column,
            progress=stage,
            chain=chain,
            scales=scales,
            chain_spec=spec,
        )
        png = _plot_png(lambda p: plot_fit(result, p, title=f"{column}: {obj['model']}"))
        return obj, png, unit, sensor

    @reactive.extended_task
    async def fit_task(*args):
        return await asyncio.to_thread(_fit_worker, *args)

    fit_error: reactive.Value[str | None] = reactive.Value(None)

    @reactive.effect
    @reactive.event(input.fit)
    def _fit():
        fit_error.set(None)
        if fit_task.status() == "running":
            fit_error.set("A fit is running; wait for it to finish.")
            return
        try:
            model = results.model_string(list(input.terms()), int(input.gm_count() or 0))
            freq = input.freq()
            if not freq or not freq > 0:
                raise ValueError("give the sampling frequency in Hz (> 0)")
            vals, msg = values()
            if vals is None:
                raise ValueError(msg[1] if msg else "no data")
            src, _ = source()
            ci = None if input.ci() == "none" else input.ci()
            B = int(input.B() or 100)
            if ci == "bootstrap" and B < 2:
                raise ValueError("the bootstrap needs at least 2 replications")
            chain, scales = results.resolve_chain(
                input.chain(), input.column(), float(freq), input.scales(), ci, n=len(vals)
            )
            srcs, _ = sources()
            if len(srcs) > 1:
                if chain is not None or scales:
                    raise ValueError("a signal chain or a scale range is not available with several recordings")
                vals = (srcs,)
        except Exception as err:  # noqa: BLE001
            fit_error.set(_error_text(err))
            return
        file = src.display_name or str(src.path)
        sensor = input.sensor() if input.sensor() != "auto" else results.sensor_of(input.column())
        fit_task.invoke(
            vals,
            model,
            float(freq),
            bool(input.robust()),
            input.weighting(),
            ci,
            B,
            file,
            input.column(),
            input.unit(),
            sensor,
            chain,
            scales,
            input.chain(),
        )

    @reactive.effect
    def _fit_done():
        if fit_task.status() != "success":
            return
        obj, png, unit, sensor = fit_task.result()  # unit and sensor as they were when "Fit Model" was clicked
        with reactive.isolate():
            d = dict(fits_by_sensor())
            old = last_fit()
            last_fit.set({"obj": obj, "png": png, "unit": unit})
        if old is not None and old["png"] != png:  # one figure per session on disk, not one per fit
            Path(old["png"]).unlink(missing_ok=True)
        if sensor:
            d[sensor] = obj
            fits_by_sensor.set(d)
        ui.update_navset("tabs", selected="summary")

    @render.ui
    def fit_status():
        st = fit_task.status()
        if fit_error() is not None:
            return _msg(fit_error(), id="fit-error")
        if st == "running":
            reactive.invalidate_later(0.5)
            elapsed = time.monotonic() - progress["t0"]
            return ui.div(
                ui.div(
                    ui.div(class_="progress-bar progress-bar-striped progress-bar-animated", style="width: 100%"),
                    class_="progress my-2",
                ),
                ui.p(f"Fitting... {progress['stage']} ({elapsed:.0f} s)", class_="small"),
                id="fit-progress",
            )
        if st == "error":
            try:
                fit_task.result()
            except Exception as err:  # noqa: BLE001
                return _msg(f"The fit failed: {_error_text(err)}", id="fit-error")
        if st == "success":
            return ui.p("Fit done: see the Summary tab.", class_="small text-success", id="fit-done")
        return None

    @render.ui
    def summary():
        lf = last_fit()
        if lf is None:
            return _msg("Choose a dataset, a channel and model components, then click “Fit Model”.", "info")
        d, unit = lf["obj"], lf["unit"]
        eh, er, kh, kr = results.tables(d, unit)
        joint = None
        if "replicates" in d:  # several recordings: the per-run agreement table and the test's verdict
            rh, rr, verdict = replicates.replicate_table(d)
            joint = ui.div(
                ui.h6("Replicates: each run against the joint model"),
                ui.div(_html_table("replicates-table", rh, rr), style="overflow-x: auto"),
                ui.p(verdict, id="agreement"),
            )
        files = f"{len(d['file'])} recordings" if isinstance(d["file"], list) else d["file"]
        return ui.div(
            ui.p(
                ui.tags.b(f"{'Joint ' if joint else ''}GMWM fit of {d['model']}"),
                f" to {d['column']} of {files} at {d['freq']:g} Hz, "
                f"N = {d['n']}, {'robust' if d['robust'] else 'classic'} WV",
                id="fit-title",
            ),
            joint,
            ui.layout_columns(
                ui.card(
                    ui.card_header("Estimated parameters"),
                    ui.div(_html_table("est-table", eh, er), style="overflow-x: auto"),
                ),
                ui.card(
                    ui.card_header("Kalman-filter parameters"),
                    ui.div(_html_table("kf-table", kh, kr), style="overflow-x: auto"),
                ),
                col_widths=(6, 6),
            ),
            ui.p(
                "“at boundary”: the component was driven to its boundary (a negligible share of the fitted WV at "
                "every scale, or a GM correlation time at its clamp): the data do not support it.",
                class_="small",
            )
            if any(c["at_boundary"] for c in d["components"])
            else None,
            ui.p(results.gof_text(d), id="gof"),
            ui.div(
                ui.download_button("dl_csv", "KF table (CSV)", class_="btn-sm me-2"),
                ui.download_button("dl_json", "JSON", class_="btn-sm me-2"),
                ui.download_button("dl_yaml", "Kalibr imu.yaml", class_="btn-sm"),
                class_="mb-3",
            ),
            ui.output_image("fit_plot", height="auto"),
        )

    @render.image
    def fit_plot():
        lf = last_fit()
        if lf is None:
            return None
        return {"src": lf["png"], "width": "760px", "alt": "fitted wavelet variance"}

    @render.download_button(filename="kf_table.csv", media_type="text/csv")
    def dl_csv():
        lf = last_fit()
        yield results.kf_csv(lf["obj"], lf["unit"])

    @render.download_button(filename="gmwm_fit.json", media_type="application/json")
    def dl_json():
        yield results.kf_json(last_fit()["obj"])

    @render.download_button(filename="imu.yaml", media_type="application/x-yaml")
    def dl_yaml():
        lf = last_fit()
        yield results.kalibr_yaml(fits_by_sensor(), lf["obj"]["freq"] if lf else None)


def create_app() -> App:
    return App(build_ui(), server, static_assets={"/gmwm-static": STATIC})


def main(host: str = "127.0.0.1", port: int = 0) -> int:
    """Serve the app; port 0 picks a free one. Prints the address (tests wait for that line)."""
    import socket

    import uvicorn

    from faces.fit_cmd import enable_compile_cache

    enable_compile_cache()
    threading.Thread(target=_warm_imports, daemon=True).start()
    with socket.socket() as s:  # a taken port is said plainly, before uvicorn logs it as a crash
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn binds: a TIME_WAIT port is free
        try:
            s.bind((host, port))
        except OSError as err:
            raise ValueError(f"cannot serve on {host}:{port} ({err.strerror}); pass --port 0 for a free port") from None
        port = s.getsockname()[1]
    print(f"gmwm app: serving on http://{host}:{port}", flush=True)
    uvicorn.run(create_app(), host=host, port=port, log_level="warning")
    return 0


def _warm_imports() -> None:
    """Import JAX and the estimator while the user picks a dataset, so the first WV or fit is not slowed by it."""
    try:
        import estimator.gmwm  # noqa: F401
    except Exception:  # noqa: BLE001 - a failing import is reported when a fit needs it
        pass
