"""The kind of machine a session was created on: what decides the last bits of its results.

A seed gives the same demonstrations, weights and evaluations bit for bit on one kind of host,
not across kinds: torch picks AVX2 or AVX512 convolution kernels and numpy its SIMD loops by
the CPU, and their floating point differs in the last bits, which training and closed-loop
rollouts then carry (docs/format.md). Recording the host beside the versions lets a reader
tell such a difference from a changed result.
"""

from __future__ import annotations

import platform
from pathlib import Path

from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__


def cpu_model(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """The CPU's model name as the kernel reports it, else what ``platform`` knows."""
    try:
        for line in cpuinfo.read_text(errors="replace").splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and value.strip():
                return value.strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def numpy_simd() -> list[str]:
    """The SIMD targets numpy dispatches to on this CPU (beyond its baseline)."""
    return [name for name in __cpu_dispatch__ if __cpu_features__.get(name)]


def host_description() -> dict:
    import torch  # only for its CPU capability: the session readers never load torch

    return {
        "machine": platform.machine(),
        "cpu": cpu_model(),
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "numpy_simd": numpy_simd(),
    }


def kernel_signature(host: dict) -> str:
    """What two hosts must share to give the same bits: ``torch AVX2, numpy X86_V3``."""
    return f"torch {host['torch_cpu_capability']}, numpy {'+'.join(host['numpy_simd']) or 'baseline'}"
