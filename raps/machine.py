"""The machine a run ran on, and the reproducible-kernels mode that makes CPU runs identical across machines.

torch picks its CPU kernels by the instruction set it finds: ATen's vectorized kernels by its CPU
capability (AVX-512 over AVX2 where present), MKL's GEMMs by its own dispatch, oneDNN's convolutions by
JIT code for the widest ISA. Two machines of different kinds then round differently and a trial's
metrics.csv differs from the first gradient update on. The mode pins every one of these paths, before
torch loads, to the one that all x86-64 CPUs with AVX2 share (`PINNED`): MKL's Conditional Numerical
Reproducibility branch `MKL_CBWR=AVX2`, `ATEN_CPU_CAPABILITY=avx2`, oneDNN's maximum ISA AVX2, one
thread (reductions split over threads round differently), and `torch.use_deterministic_algorithms`.

What stays machine-specific, and is therefore recorded (`record`), is what the mode cannot pin: on CPUs
that are not Intel's, MKL honours only its AUTO and COMPATIBLE branches and runs `MKL_CBWR=AVX2` as AUTO
(still deterministic on that CPU, not promised equal to Intel's AVX2 branch; `MKL_CBWR=COMPATIBLE` set by
hand is MKL's one branch promised across vendors, and the mode keeps a value the user set), the torch and
MKL builds, and GPUs (the mode pins CPU kernels only).

`pin_environment` runs before torch is imported (`raps train` calls it first thing; a sweep trial's child
process gets `mode_environment` from its parent); `enter_mode` finishes the mode once torch is loaded and
says whether it is in effect. Importing this module imports no torch; `record` does, `cpu_record` and
`describe` do not (a sweep's Ray actors describe their node without torch).
"""

from __future__ import annotations

import ctypes
import os
import platform
import subprocess
import sys
import warnings

#: The environment of the mode: every variable that picks a CPU kernel path, read once when torch (and
#: MKL, oneDNN, OpenMP inside it) loads, so it must be in place before `import torch`.
PINNED: dict[str, str] = {
    "MKL_CBWR": "AVX2",
    "ATEN_CPU_CAPABILITY": "avx2",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "DNNL_MAX_CPU_ISA": "AVX2",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}
#: Variables whose value the user may choose instead of ours (e.g. MKL_CBWR=COMPATIBLE, the branch MKL
#: promises across Intel and other vendors' CPUs): the mode keeps a value already set.
USER_CHOICE = ("MKL_CBWR",)
#: The CPU flags that decide which kernels torch, MKL and oneDNN run.
KERNEL_FLAGS = (
    "sse4_2",
    "avx",
    "fma",
    "f16c",
    "avx2",
    "avx512f",
    "avx512bw",
    "avx512_vnni",
    "avx512_bf16",
    "avx512_fp16",
    "amx_tile",
    "amx_bf16",
    "amx_int8",
)
#: MKL's CNR branch numbers (mkl_cbwr_get), by name.
MKL_BRANCHES = {0: "OFF", 1: "OFF", 2: "AUTO", 3: "COMPATIBLE", 4: "SSE2", 6: "SSSE3", 7: "SSE4_1"}
MKL_BRANCHES.update({8: "SSE4_2", 9: "AVX", 10: "AVX2", 11: "AVX512_MIC", 12: "AVX512", 14: "AVX512_E1"})


def cpu_record() -> dict:
    """The CPU as /proc/cpuinfo describes its first processor: vendor, model name, family / model /
    stepping, the kernel-picking flags it has, the CPUs this process may run on. Torch-free."""
    fields: dict[str, str] = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if not line.strip():
                    if fields:
                        break  # the first processor's block is enough: a VM's CPUs are alike
                    continue
                key, _, value = line.partition(":")
                fields.setdefault(key.strip(), value.strip())
    except OSError:
        pass
    flags = set(fields.get("flags", "").split())
    allowed = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()

    def number(key: str) -> int | None:
        return int(fields[key]) if fields.get(key, "").isdigit() else None

    return {
        "arch": platform.machine(),
        "vendor": fields.get("vendor_id", ""),
        "model_name": fields.get("model name", "") or platform.processor(),
        "family": number("cpu family"),
        "model": number("model"),
        "stepping": number("stepping"),
        "flags": [f for f in KERNEL_FLAGS if f in flags],
        "cpus": os.cpu_count(),
        "cpus_allowed": allowed,
    }


def isa(cpu: dict) -> str:
    """The widest kernel-picking ISA a CPU has, in a few words: 'AVX2', 'AVX-512 (bf16, AMX)', ..."""
    flags = set(cpu.get("flags", ()))
    if "avx512f" in flags:
        extra = [n for f, n in (("avx512_bf16", "bf16"), ("amx_tile", "AMX")) if f in flags]
        return "AVX-512" + (f" ({', '.join(extra)})" if extra else "")
    for flag, name in (("avx2", "AVX2"), ("avx", "AVX"), ("sse4_2", "SSE4.2")):
        if flag in flags:
            return name
    return "no AVX" if cpu.get("arch") in ("x86_64", "AMD64") else cpu.get("arch", "")


def describe(cpu: dict | None = None) -> str:
    """One line naming the machine closely enough to tell whether an exact rerun can match: e.g.
    'AMD EPYC (AuthenticAMD family 25 model 1 stepping 1), AVX2, 2 cores, Python 3.12.3, Linux'."""
    cpu = cpu_record() if cpu is None else cpu
    kind = " ".join(
        f"{key} {cpu[key]}" for key in ("family", "model", "stepping") if cpu.get(key) is not None
    )
    ident = ", ".join(x for x in (cpu.get("vendor", ""), kind) if x).replace(", family", " family")
    name = cpu.get("model_name") or cpu.get("arch", "")
    return (
        f"{name}{f' ({ident})' if ident else ''}, {isa(cpu)}, {cpu.get('cpus')} cores, "
        f"Python {platform.python_version()}, {platform.system()}"
    )


def unsupported(cpu: dict | None = None) -> str | None:
    """Why the mode cannot pin this machine's kernels (None: it can): it needs x86-64 with AVX2 and FMA."""
    cpu = cpu_record() if cpu is None else cpu
    if cpu.get("arch") not in ("x86_64", "AMD64"):
        return f"the CPU is {cpu.get('arch') or 'unknown'}, not x86-64"
    missing = [f for f in ("avx2", "fma") if f not in cpu.get("flags", ())]
    if missing:
        return f"the CPU ({cpu.get('model_name') or 'unknown'}) lacks {' and '.join(missing).upper()}"
    return None


def mode_environment(base: dict | None = None) -> dict:
    """`base` (default: this process's environment) with the mode's variables (`PINNED`) set; a
    user's own choice of the variables in `USER_CHOICE` kept."""
    env = dict(os.environ if base is None else base)
    for key, value in PINNED.items():
        if key in USER_CHOICE and env.get(key):
            continue
        env[key] = value
    return env


def _pinned(env) -> bool:
    return all(env.get(k) == v for k, v in PINNED.items() if k not in USER_CHOICE) and bool(
        env.get("MKL_CBWR")
    )


def pin_environment(reproducible: bool, device: str = "cpu") -> dict:
    """Put the mode's environment in place before torch loads, and say how that went: a status dict
    {"requested", "in_effect", "reason", "env"} that `enter_mode` completes once torch is imported.

    Not in effect (with a warning on stderr, and the reason recorded) on a machine the mode does not
    cover (not x86-64, no AVX2), or when torch was imported already without the environment (in-process
    callers: set `mode_environment()` at the start of the process, as the test suite does)."""
    status = {"requested": bool(reproducible), "in_effect": False, "reason": "", "env": {}}
    if not reproducible:
        status["reason"] = "off (--no-reproducible): kernels are the machine's own"
        return status
    why = "device cuda: the mode pins CPU kernels only" if device == "cuda" else unsupported()
    if why is None and "torch" in sys.modules and not _pinned(os.environ):
        why = "torch was imported before the mode's environment was set"
    if why is not None:
        status["reason"] = why
        warnings.warn(
            f"reproducible kernels not in effect: {why}; this run's results are exact on this "
            "machine only (recorded in machine.json)",
            stacklevel=2,
        )
        return status
    os.environ.update(mode_environment())
    status.update(in_effect=True, env={k: os.environ[k] for k in PINNED})
    return status


def enter_mode(status: dict, device: str = "cpu") -> dict:
    """With torch loaded: finish the mode `pin_environment` started (one torch thread, deterministic
    algorithms) and check that torch runs the pinned path; returns the completed status. A run whose
    device resolved to CUDA keeps the CPU side pinned but is recorded as not in effect."""
    if not status.get("in_effect"):
        return status
    import torch

    if device == "cuda":
        status.update(in_effect=False, reason="device cuda: the mode pins CPU kernels only")

    torch.set_num_threads(1)
    # warn_only: an op without a deterministic kernel warns (naming itself) instead of stopping a run.
    torch.use_deterministic_algorithms(True, warn_only=True)
    capability = torch.backends.cpu.get_cpu_capability()
    if capability != "AVX2":
        status.update(in_effect=False, reason=f"torch runs its {capability} kernels, not AVX2")
        warnings.warn(f"reproducible kernels not in effect: {status['reason']}", stacklevel=2)
    return status


def mkl_branch() -> str | None:
    """The CNR branch MKL inside torch runs ('AVX2', 'AUTO' (its own dispatch), 'OFF', ...), read from
    MKL itself; None where torch has no MKL or does not export its service symbols."""
    import torch

    lib = os.path.join(os.path.dirname(torch.__file__), "lib", "libtorch_cpu.so")
    try:
        get = ctypes.CDLL(lib).mkl_serv_cbwr_get
    except (OSError, AttributeError):
        return None
    get.restype, get.argtypes = ctypes.c_int, [ctypes.c_int]
    value = get(1)  # MKL_CBWR_BRANCH
    return MKL_BRANCHES.get(value, str(value))


def torch_record() -> dict:
    """The torch build and the kernels it runs in this process: versions of torch, MKL and oneDNN (from
    `torch.__config__.show()`), ATen's CPU capability, MKL's branch, oneDNN on or off, threads."""
    import torch

    shown = torch.__config__.show()

    def line(marker: str) -> str:
        return next((s.strip(" -") for s in shown.splitlines() if marker in s), "")

    return {
        "torch": torch.__version__,
        "mkl": line("Math Kernel Library"),
        "onednn": line("MKL-DNN") or line("oneDNN"),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "mkl_branch": mkl_branch(),
        "mkldnn_enabled": bool(torch.backends.mkldnn.is_available() and torch.backends.mkldnn.enabled),
        "threads": torch.get_num_threads(),
        "interop_threads": torch.get_num_interop_threads(),
        "deterministic": torch.are_deterministic_algorithms_enabled(),
        "cuda": torch.version.cuda,
    }


def record(with_torch: bool = True) -> dict:
    """The machine precisely: `cpu_record`, Python, the OS, the kernel-picking environment variables as
    set, and (with_torch) `torch_record`. What a run's machine.json and a sweep trial's launch hold."""
    import numpy

    out = {
        "description": describe(),
        "cpu": cpu_record(),
        "python": platform.python_version(),
        "system": f"{platform.system()} {platform.release()}",
        "numpy": numpy.__version__,
        "environment": {k: os.environ.get(k) for k in PINNED},
    }
    if with_torch:
        out["torch"] = torch_record()
    else:
        try:
            from importlib.metadata import version

            out["torch"] = {"torch": version("torch")}
        except Exception:  # no torch installed where the record is made (a bare Ray node)
            out["torch"] = {}
    return out


def kernel_key(rec: dict) -> dict:
    """What must match for an exact rerun in the mode: the CPU vendor and ISA class, the kernel path
    torch and MKL run, the torch and MKL builds, the thread count."""
    cpu, t = rec.get("cpu", {}), rec.get("torch", {})
    return {
        "vendor": cpu.get("vendor"),
        "arch": cpu.get("arch"),
        "torch": t.get("torch"),
        "mkl": t.get("mkl"),
        "onednn": t.get("onednn"),
        "cpu_capability": t.get("cpu_capability"),
        "mkl_branch": t.get("mkl_branch"),
        "threads": t.get("threads"),
    }


def machine_line(rec: dict) -> str:
    """The reports' machine line of a structured record: CPU model and kind, ISA, the kernel path torch
    ran and whether the reproducible mode was on, e.g. 'AMD EPYC (AuthenticAMD family 25 model 1
    stepping 1), AVX2, 2 cores, ...; torch 2.13.0, kernels AVX2, MKL branch AUTO, 1 thread'."""
    line = rec.get("description") or describe(rec.get("cpu"))
    t = rec.get("torch", {})
    parts = [f"torch {t['torch']}"] if t.get("torch") else []
    if t.get("cpu_capability"):
        parts.append(f"kernels {t['cpu_capability']}")
    if t.get("mkl_branch"):
        parts.append(f"MKL branch {t['mkl_branch']}")
    if t.get("threads"):
        parts.append(f"{t['threads']} thread{'s' if t['threads'] != 1 else ''}")
    mode = rec.get("reproducible")
    if isinstance(mode, dict):
        state = "on" if mode.get("in_effect") else f"off ({mode.get('reason')})"
        parts.append(f"reproducible mode {state}")
    return line + (f"; {', '.join(parts)}" if parts else "")


def write_run_record(run, status: dict, resumed: bool) -> dict:
    """Append this launch of a run to `<run>/machine.json` ({"launches": [...]}, one per `raps train`
    start or resume): time, whether it resumed, `record()` and the mode's status. Returns the launch."""
    import datetime as _dt
    import json
    from pathlib import Path

    path = Path(run) / "machine.json"
    try:
        launches = json.loads(path.read_text()).get("launches", [])
    except (OSError, ValueError):
        launches = []
    launch = {
        "time": _dt.datetime.now().isoformat(timespec="seconds"),
        "resumed": resumed,
        **record(),
        "reproducible": status,
    }
    if (
        launches
        and launches[-1].get("reproducible", {}).get("in_effect")
        and (kernel_key(launches[-1]) != kernel_key(launch))
    ):
        warnings.warn(
            f"{run}: resumed on another kernel path than the run started on "
            f"({machine_line(launches[-1])} vs {machine_line(launch)}); the rest of the run is not an "
            "exact continuation",
            stacklevel=2,
        )
    tmp = path.with_name("machine.json.tmp")
    tmp.write_text(json.dumps({"launches": [*launches, launch]}, indent=2))
    tmp.replace(path)
    return launch


def source_commit() -> str | None:
    """The git commit of the installed raps source where it is a checkout (None otherwise): what the
    records of plans, datasets and priors name as the code that made them."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=os.path.dirname(os.path.abspath(__file__)),
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return (out.stdout.strip() or None) if out.returncode == 0 else None


def hash_tensors(digest, state: dict, prefix: str = "") -> None:
    """Feed a state dict's tensors to a hashlib digest: each tensor's `prefix`, name, dtype, shape and
    bytes, in name order, so that equal weights hash equal whatever the files' pickling or timestamps.
    Anything in it that is not a tensor is refused by name (it would need its own rule)."""
    import torch

    for name in sorted(state):
        value = state[name]
        if not isinstance(value, torch.Tensor):
            raise TypeError(f"hash_tensors: {prefix}{name} is not a tensor but {type(value).__name__}")
        t = value.detach().contiguous().cpu()
        digest.update(f"{prefix}{name}:{t.dtype}:{tuple(t.shape)}".encode())
        digest.update(t.numpy().tobytes())
