"""Progress output: a plain line every few percent when the log is not a terminal, for every trainer."""

import dataclasses
import io

import pytest
from tiny_run import tiny

from raps.progress import LineProgress
from raps.train import train


def test_line_progress_prints_once_per_step_of_percent():
    out = io.StringIO()
    bar = LineProgress(1000, desc="sac t", every_percent=5, stream=out)
    for _ in range(1000):
        bar.update(1)
    bar.set_postfix(success="0.50")
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 20
    assert lines[0].startswith("sac t: 50/1000 steps (5%)")
    assert lines[-1].startswith("sac t: 1000/1000 steps (100%)")
    assert "\r" not in out.getvalue()


def test_line_progress_resumed_run_and_large_updates():
    out = io.StringIO()
    bar = LineProgress(100, initial=40, desc="d", every_percent=10, stream=out)
    bar.update(35)  # crosses 50, 60 and 70 at once: one line
    bar.close()  # 75 was not printed yet: close prints it
    lines = out.getvalue().splitlines()
    assert len(lines) == 1 and "75/100" in lines[0]


@pytest.mark.parametrize("bad", [{"total": 0}, {"total": 10, "every_percent": 0}])
def test_line_progress_rejects_bad_settings(bad):
    with pytest.raises(ValueError, match="total|every_percent"):
        LineProgress(**bad)


@pytest.mark.train_smoke
@pytest.mark.parametrize("algo", ["sac", "dreamer"])
def test_training_log_is_lines_not_a_redrawn_bar(tmp_path, capfd, algo):
    cfg = dataclasses.replace(tiny(tmp_path / algo, algo, "primitives", total=40), progress=True)
    train(cfg)
    out, err = capfd.readouterr()
    assert "\r" not in out + err  # no bar frames in a non-interactive log
    progress = [ln for ln in out.splitlines() if " steps (" in ln and "/40 steps" in ln]
    assert 1 <= len(progress) <= 21
    assert "40/40 steps (100%)" in progress[-1]
