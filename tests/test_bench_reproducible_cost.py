"""`raps bench reproducible-cost`: each side in its own fresh process with its own environment (the mode's
pins, or none with one thread or torch's default), timed blocks in turn, a report with every side's min
and median and the mode's ratios. Tiny sizes here; the real run's numbers are in the benchmarks record."""

import pytest

from raps import machine
from raps.bench import reproducible_cost
from raps.bench.common import recording
from raps.cli import main

TINY = reproducible_cost.Sizes(
    sac_batch=8,
    sac_net=(8, 8),
    sac_buffer=32,
    sac_chunk=2,
    dreamer={"model_hidden": 8, "deter": 8, "stoch": 2, "rssm_hidden": 8, "batch_size": 2},
)


def test_each_side_gets_its_own_environment():
    base = {"ATEN_CPU_CAPABILITY": "default", "OMP_NUM_THREADS": "8", "MKL_CBWR": "AVX2", "PATH": "/bin"}
    on = reproducible_cost.side_environment(True, 1, base)
    assert {k: on[k] for k in machine.PINNED} == machine.PINNED and on["PATH"] == "/bin"
    one = reproducible_cost.side_environment(False, 1, base)
    assert one["OMP_NUM_THREADS"] == one["MKL_NUM_THREADS"] == "1"
    assert not {"ATEN_CPU_CAPABILITY", "MKL_CBWR", "ONEDNN_MAX_CPU_ISA"} & set(one)
    default = reproducible_cost.side_environment(False, None, base)
    assert not set(machine.PINNED) & set(default) and default["PATH"] == "/bin"
    compatible = reproducible_cost.side_environment(True, 1, base, mkl_branch="COMPATIBLE")
    assert compatible["MKL_CBWR"] == "COMPATIBLE" and compatible["ATEN_CPU_CAPABILITY"] == "avx2"


@pytest.mark.slow  # ~30 s; a benchmark's own run (`make test-slow`)
@pytest.mark.skipif(machine.unsupported() is not None, reason=f"reproducible mode: {machine.unsupported()}")
def test_tiny_run_times_every_side_and_records_the_ratios(tmp_path):
    record = tmp_path / "bench.md"
    with recording(record):
        result = reproducible_cost.run(repeats=2, block_seconds=0.01, sizes=TINY)
    sides = [side[0] for side in reproducible_cost.SIDES]
    for what in ("sac", "dreamer"):
        assert list(result[what]) == sides
        assert all(0 < low <= mid for low, mid in result[what].values())
        assert all(n[what] >= 2 * {"sac": 2, "dreamer": 1}[what] for n in result["updates"].values())
    on, one, default, compatible = (result["sides"][s] for s in sides)
    assert compatible["in_effect"] and compatible["mkl_branch"] == "COMPATIBLE"
    assert on["in_effect"] and on["deterministic"] and on["cpu_capability"] == "AVX2"
    assert on["threads"] == one["threads"] == 1 and not one["in_effect"] and not one["deterministic"]
    assert not default["requested"] and on["dreamer"].startswith("2 x 6, hidden 8")
    text = record.read_text()
    assert "### Reproducible-kernels mode: cost per update (on vs off)" in text
    assert "`raps bench reproducible-cost --repeats 2 --block-seconds 0.01`" in text
    assert "| SAC gradient step |" in text and "| Dreamer update |" in text
    assert "COMPATIBLE / on (median; min)" in text
    assert "on: torch" in text and "mode in effect" in text and "off, 1 thread: torch" in text


def test_the_cli_passes_its_flags_and_refuses_bad_ones(monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(reproducible_cost, "run", lambda **kwargs: calls.append(kwargs))
    assert main(["bench", "reproducible-cost", "--repeats", "3", "--block-seconds", "0.5"]) == 0
    assert calls == [{"repeats": 3, "block_seconds": 0.5}]
    assert main(["bench", "reproducible-cost", "--block-seconds", "0"]) == 2
    assert "--block-seconds must be a positive number" in capsys.readouterr().err
