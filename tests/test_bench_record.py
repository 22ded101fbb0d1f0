"""`raps bench`: a benchmark prints its report and writes no file unless `--record FILE` names one;
`raps bench episode` takes the real-robot latency model's parameters as flags (ms)."""

import pytest

from raps.bench.latency import RobotLatency
from raps.cli import main, parse

BENCH = ["bench", "import-time", "--repeats", "1"]  # the quickest real benchmark (a few interpreters)


def test_a_bench_prints_its_report_and_writes_nothing_where_it_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(BENCH) == 0
    assert "### Import time" in capsys.readouterr().out
    assert not any(tmp_path.iterdir())  # no docs/benchmarks.md, no docs/


def test_record_appends_the_report_to_the_file_named(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    record = tmp_path / "notes" / "bench.md"
    record.parent.mkdir()
    for _ in range(2):
        assert main([*BENCH, "--record", str(record)]) == 0
    text = record.read_text()
    assert text.startswith("# Benchmarks") and text.count("### Import time") == 2
    assert "- command: `raps bench import-time`" in text
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["bench.md", "notes"]
    assert f"(appended to {record})" in capsys.readouterr().out


def test_record_into_a_missing_directory_is_refused_before_the_bench_runs(tmp_path, monkeypatch, capsys):
    from raps.bench import imports

    monkeypatch.setattr(imports, "run", lambda **kwargs: pytest.fail("the benchmark ran"))
    assert main([*BENCH, "--record", str(tmp_path / "no" / "bench.md")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main([*BENCH, "--record", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err


def test_every_benchmark_takes_record(capsys):
    from raps.bench.registry import BENCHMARKS

    for name in BENCHMARKS:
        assert parse(["bench", name, "--record", "x.md"]).record.name == "x.md"


FLAGS = {
    "--control-period-ms": "control_period_s",
    "--policy-latency-ms": "policy_latency_s",
    "--round-trip-ms": "round_trip_s",
    "--image-capture-ms": "image_capture_s",
}


def test_episode_bench_takes_the_latency_model_as_flags_in_ms(monkeypatch):
    from raps.bench import episode

    calls = []
    monkeypatch.setattr(episode, "run", lambda *args, **kwargs: calls.append((args, kwargs)))
    assert main(["bench", "episode"]) == 0
    assert calls.pop() == (("metaworld-drawer-close",), {"latency": RobotLatency()})
    argv = [
        "bench",
        "episode",
        "--round-trip-ms",
        "25",
        "--control-period-ms",
        "1",
        "--image-capture-ms",
        "0",
    ]
    assert main(argv) == 0
    (_, kwargs) = calls.pop()
    assert kwargs["latency"] == RobotLatency(round_trip_s=0.025, control_period_s=0.001, image_capture_s=0.0)
    assert episode.latency_flags(kwargs["latency"]) == (
        " --control-period-ms 1 --round-trip-ms 25 --image-capture-ms 0"
    )


@pytest.mark.parametrize("flag", FLAGS)
@pytest.mark.parametrize("value", ["-1", "nan", "inf"])
def test_a_bad_latency_is_an_error_naming_the_flag(flag, value, monkeypatch, capsys):
    from raps.bench import episode

    monkeypatch.setattr(episode, "run", lambda *a, **k: pytest.fail("the benchmark ran"))
    assert main(["bench", "episode", flag, value]) == 2
    assert f"{flag} must be a finite number >= 0 (ms)" in capsys.readouterr().err


def test_episode_help_names_the_latency_flags_with_units(capsys):
    with pytest.raises(SystemExit):
        main(["bench", "episode", "--help"])
    out = capsys.readouterr().out
    for flag in [*FLAGS, "--record"]:
        assert flag in out
    assert out.count("ms") >= 4


def test_the_report_says_which_parameters_were_given():
    from raps.bench.latency import ASSUMPTIONS, PAPER_PROTOCOL, model_lines

    lines = "\n".join(model_lines(PAPER_PROTOCOL, 0.0025, RobotLatency(round_trip_s=0.05)))
    assert "round trip 50.0 ms: given" in lines and ASSUMPTIONS["policy_latency_s"] in lines
