"""The project's one atomic writer (sim/files.py): a figure gets the permissions of a plain ``open``
and a failed write leaves nothing behind."""

import os

import pytest

from sim.files import save_figure, write_atomic


class _Figure:  # what save_figure needs of a matplotlib figure
    def __init__(self, fail=False):
        self.fail = fail

    def savefig(self, fh, *, format, dpi, bbox_inches):
        if self.fail:
            fh.write(b"half")
            raise RuntimeError("the renderer failed")
        fh.write(f"{format} {dpi} {bbox_inches}".encode())


def test_figures_and_text_get_one_permission_policy(tmp_path):
    plain = tmp_path / "plain.txt"
    plain.write_text("x")  # what open() gives under this umask
    save_figure(_Figure(), tmp_path / "sub" / "fig.png", dpi=110)
    write_atomic(tmp_path / "t.md", "y")
    assert (tmp_path / "sub" / "fig.png").read_bytes() == b"png 110 tight"
    mode = lambda p: os.stat(p).st_mode & 0o777  # noqa: E731
    assert mode(tmp_path / "sub" / "fig.png") == mode(plain) == mode(tmp_path / "t.md")


def test_a_failed_figure_leaves_no_file(tmp_path):
    with pytest.raises(RuntimeError):
        save_figure(_Figure(fail=True), tmp_path / "fig.pdf")
    assert list(tmp_path.iterdir()) == []
