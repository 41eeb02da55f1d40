"""gmwm bench: a tiny run writes the Pareto table and figure; the Pareto rule and the grid."""

import pytest

from faces.cli import main
from validation.bench_pareto import Setting, grid, pareto_front


def test_pareto_front_rule():
    # (time, error): (3, 1) is dominated by (2, 1) (faster, as accurate); (1, 5) and (4, 0.5) are not.
    pts = [(1.0, 5.0), (2.0, 1.0), (3.0, 1.0), (4.0, 0.5), (4.0, 0.6)]
    assert pareto_front(pts) == [True, True, False, True, False]


def test_grid_varies_one_setting_at_a_time():
    g = grid([14, 16], 16, ["robust", "f32"], allan=True, extras=False)
    assert g == [
        Setting(14),
        Setting(16),
        Setting(16, robust=True),
        Setting(16, dtype="f32"),
        Setting(14, method="allan"),
        Setting(16, method="allan"),
        Setting(14, method="mle"),
        Setting(16, method="mle"),
    ]
    assert grid([14], 14, [], allan=False, extras=False, mle=False) == [Setting(14)]
    assert Setting(16, levels_drop=3).levels == 12


@pytest.mark.slow  # a whole (tiny) benchmark run, about 50 s on 2 cores
def test_tiny_bench_writes_table_and_figure(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("GMWM_CACHE_DIR", str(tmp_path / "cache"))
    md, png = tmp_path / "pareto.md", tmp_path / "pareto.png"
    code = main(
        [
            "bench",
            "--lengths",
            "7",
            "--reps",
            "3",
            "--batch",
            "3",
            "--variants",
            "none",
            "--out-md",
            str(md),
            "--out-png",
            str(png),
        ]
    )
    assert code == 0
    text = md.read_text()
    assert "| GMWM N=2^7 J=6 classic diag starts=4 f64 |" in text
    assert "| Allan slope fit, N=2^7 |" in text
    assert "| Whittle ML (GMWM start), N=2^7 |" in text  # the efficient baseline (issue 17)
    assert text.count("★") >= 1  # the fastest row is always on the front
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_file()) == ["pareto.md", "pareto.png"]  # no temp files
    assert main(["bench", "--lengths", "3", "--out-md", str(md)]) == 2
    assert "--lengths" in capsys.readouterr().err
