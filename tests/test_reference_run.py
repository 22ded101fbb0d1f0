"""The reproducible mode end to end: `raps train` reruns each committed reference run (tests/data/
reference_run/ for SAC, tests/data/reference_run_dreamer/ for a tiny Dreamer; `reference_run.py`) and
writes the same metrics.csv (timing columns aside) and the same final weights on any machine the mode
covers; a failure names the machine the reference ran on and this one."""

import json

import pytest
import reference_run

from raps import machine

pytestmark = pytest.mark.skipif(
    machine.unsupported() is not None, reason=f"reproducible mode: {machine.unsupported()}"
)


def _machines(expected: dict, launch: dict) -> str:
    here, there = machine.kernel_key(launch), machine.kernel_key(expected)
    differ = {k: (there[k], here[k]) for k in here if here[k] != there[k]}
    return (
        f"reference machine: {machine.machine_line(expected)}\n"
        f"this machine:      {machine.machine_line(launch)}\n"
        f"what differs in the kernel path (reference, here): {differ or 'nothing recorded'}"
    )


@pytest.mark.parametrize("ref", reference_run.REFERENCES.values(), ids=list(reference_run.REFERENCES))
def test_raps_train_reproduces_the_committed_reference_run_exactly(ref, tmp_path):
    reference = ref.reference()
    expected = {**reference["machine"], "reproducible": reference["reproducible"]}
    out = ref.run(tmp_path / "run")  # the mode's variables removed: raps train pins them
    launch = reference_run.launch(out)
    assert launch["reproducible"]["in_effect"], launch["reproducible"]
    assert launch["torch"]["cpu_capability"] == "AVX2" and launch["torch"]["threads"] == 1
    assert json.loads((out / "config.json").read_text())["config"]["reproducible"] is True

    want = reference_run.rows(ref.data / "metrics.csv")
    got = reference_run.rows(out / "metrics.csv")
    differing = [
        (w["env_steps"], k, w[k], g.get(k))
        for w, g in zip(want, got, strict=False)
        for k in w
        if w[k] != g.get(k)
    ]
    assert len(got) == len(want) and not differing, (
        f"{ref.name}: metrics.csv differs from the reference run ({len(differing)} cells; first: "
        f"{differing[:3]}; "
        f"rows {len(got)} vs {len(want)})\n" + _machines(expected, launch)
    )
    assert ref.weights_hash(out) == reference["weights_sha256"], (
        f"{ref.name}: final weights differ from the reference run's\n" + _machines(expected, launch)
    )
