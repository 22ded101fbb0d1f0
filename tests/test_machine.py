"""`raps.machine`: the machine record, the reproducible mode's environment, and that the mode is in place
inside a sweep trial's process (child_env)."""

import json
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from raps import machine
from raps.agents.config import TrainConfig
from raps.runs import config_from_json
from raps.sweep import trial

needs_mode = pytest.mark.skipif(
    machine.unsupported() is not None, reason=f"reproducible mode: {machine.unsupported()}"
)


def test_cpu_record_names_vendor_model_and_the_kernel_picking_flags():
    cpu = machine.cpu_record()
    assert set(cpu) >= {"arch", "vendor", "model_name", "family", "model", "stepping", "flags", "cpus"}
    assert set(cpu["flags"]) <= set(machine.KERNEL_FLAGS)
    line = machine.describe(cpu)
    assert machine.isa(cpu) in line and f"{cpu['cpus']} cores" in line
    if cpu["family"] is not None:
        assert f"family {cpu['family']} model {cpu['model']}" in line


def test_isa_names_the_widest_path():
    assert machine.isa({"flags": ["avx", "fma", "avx2"]}) == "AVX2"
    assert machine.isa({"flags": ["avx2", "avx512f", "avx512_bf16", "amx_tile"]}) == "AVX-512 (bf16, AMX)"
    assert machine.unsupported({"arch": "aarch64", "flags": []}) == "the CPU is aarch64, not x86-64"
    assert "lacks AVX2" in machine.unsupported({"arch": "x86_64", "flags": ["avx", "fma"], "model_name": "x"})


def test_mode_environment_pins_every_kernel_variable_and_keeps_a_users_mkl_branch():
    env = machine.mode_environment({"ATEN_CPU_CAPABILITY": "default", "OMP_NUM_THREADS": "8"})
    assert {k: env[k] for k in machine.PINNED} == machine.PINNED
    kept = machine.mode_environment({"MKL_CBWR": "COMPATIBLE"})
    assert kept["MKL_CBWR"] == "COMPATIBLE" and kept["ATEN_CPU_CAPABILITY"] == "avx2"


def test_mode_off_or_not_covered_is_recorded_with_its_reason(monkeypatch):
    assert machine.pin_environment(False) == {
        "requested": False,
        "in_effect": False,
        "reason": "off (--no-reproducible): kernels are the machine's own",
        "env": {},
    }
    monkeypatch.setattr(machine, "unsupported", lambda cpu=None: "the CPU is aarch64, not x86-64")
    with pytest.warns(UserWarning, match="not in effect: the CPU is aarch64"):
        status = machine.pin_environment(True)
    assert status["requested"] and not status["in_effect"]
    with pytest.warns(UserWarning, match="device cuda"):
        assert not machine.pin_environment(True, device="cuda")["in_effect"]


def test_a_run_saved_before_the_mode_loads_as_it_ran():
    old = {"config": {"task": "metaworld-drawer-close"}, "derived": {}}
    assert config_from_json(old, TrainConfig).reproducible is False
    assert TrainConfig().reproducible is True


def test_trial_follows_its_runs_saved_mode_else_its_command(tmp_path):
    spec = {"argv": ["--total-steps", "10"], "cpus": 2}
    assert trial.trial_reproducible(spec, tmp_path / "none")
    assert not trial.trial_reproducible({**spec, "argv": ["--no-reproducible"]}, tmp_path / "none")
    (tmp_path / "config.json").write_text(json.dumps({"config": {"task": "x"}}))
    assert not trial.trial_reproducible(spec, tmp_path)  # an old run resumes without the mode


@needs_mode
def test_child_env_pins_the_mode_and_otherwise_gives_the_trials_threads():
    env = trial.child_env(2, reproducible=True)
    assert {k: env[k] for k in machine.PINNED if k != "MKL_CBWR"} == {
        k: v for k, v in machine.PINNED.items() if k != "MKL_CBWR"
    }
    plain = trial.child_env(2)
    assert plain["OMP_NUM_THREADS"] == "2" and plain["MKL_NUM_THREADS"] == "2"


@needs_mode
def test_a_trial_process_runs_torch_on_the_pinned_kernels(monkeypatch):
    # The parent asks for ATen's scalar kernels and MKL's own dispatch; the trial's env overrides both.
    monkeypatch.setenv("ATEN_CPU_CAPABILITY", "default")
    monkeypatch.delenv("MKL_CBWR", raising=False)
    probe = (
        "import json, os, torch; from raps import machine; "
        "print(json.dumps({'cap': torch.backends.cpu.get_cpu_capability(), 'mkl': machine.mkl_branch(), "
        "'threads': torch.get_num_threads(), 'env': {k: os.environ.get(k) for k in machine.PINNED}}))"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe],
        env=trial.child_env(2, reproducible=True),
        capture_output=True,
        text=True,
    )
    got = json.loads(out.stdout)
    assert got["cap"] == "AVX2" and got["threads"] == 1, got
    assert got["mkl"] in ("AVX2", "AUTO"), got  # MKL runs AVX2 as AUTO on CPUs that are not Intel's
    assert got["env"] == machine.PINNED, got
    plain = subprocess.run(
        [sys.executable, "-c", probe], env=trial.child_env(2), capture_output=True, text=True
    )
    assert json.loads(plain.stdout)["cap"] == "DEFAULT"  # without the mode the parent's choice stands


def test_machine_line_carries_cpu_model_isa_and_mode():
    rec = {
        "description": "Xeon (GenuineIntel family 6 model 143 stepping 8), AVX-512 (bf16, AMX), 2 cores",
        "torch": {"torch": "2.13.0", "cpu_capability": "AVX2", "mkl_branch": "AVX2", "threads": 1},
        "reproducible": {"in_effect": True},
    }
    line = machine.machine_line(rec)
    assert line.startswith("Xeon (GenuineIntel family 6 model 143") and "kernels AVX2" in line
    assert line.endswith("1 thread, reproducible mode on")


def test_a_resume_on_another_kernel_path_warns(tmp_path, monkeypatch):
    status = {"requested": True, "in_effect": True, "reason": "", "env": {}}
    monkeypatch.setattr(machine, "record", lambda with_torch=True: {"cpu": {"vendor": "GenuineIntel"}})
    machine.write_run_record(tmp_path, status, resumed=False)
    monkeypatch.setattr(machine, "record", lambda with_torch=True: {"cpu": {"vendor": "AuthenticAMD"}})
    with pytest.warns(UserWarning, match="another kernel path"):
        machine.write_run_record(tmp_path, status, resumed=True)
    launches = json.loads((tmp_path / "machine.json").read_text())["launches"]
    assert [x["resumed"] for x in launches] == [False, True]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        machine.write_run_record(tmp_path, status, resumed=True)  # same machine again: no warning


def test_source_commit_is_this_checkouts_head():
    head = subprocess.run(
        ["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent
    )
    assert machine.source_commit() == head.stdout.strip()


def test_hash_tensors_is_the_weights_not_the_objects_and_refuses_what_is_not_a_tensor():
    import hashlib

    import torch

    from raps.machine import hash_tensors

    def digest(state, prefix=""):
        d = hashlib.sha256()
        hash_tensors(d, state, prefix)
        return d.hexdigest()

    a = {"w": torch.arange(6.0).reshape(2, 3), "b": torch.zeros(3)}
    same = {"b": torch.zeros(3), "w": torch.arange(6.0).reshape(2, 3).t().contiguous().t()}
    assert digest(a) == digest(same)  # key order and memory layout do not matter
    assert digest(a) != digest({**a, "w": a["w"].reshape(3, 2)})  # the shape does
    assert digest(a) != digest({**a, "b": torch.zeros(3, dtype=torch.float64)})  # so does the dtype
    assert digest(a) != digest(a, prefix="policy:")
    with pytest.raises(TypeError, match=r"policy:step is not a tensor but int"):
        digest({**a, "step": 3}, prefix="policy:")
