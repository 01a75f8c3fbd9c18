"""Mixed precision of the training loops: bfloat16 autocast where the CPU makes it pay."""

from __future__ import annotations

from pathlib import Path

from de_distill.distill.choices import MIXED_PRECISION


def cpu_has_amx_bf16(cpuinfo: Path = Path("/proc/cpuinfo")) -> bool:
    """Whether the CPU reports AMX-BF16 (the flags of Linux's ``/proc/cpuinfo``; False where
    there is none)."""
    try:
        return "amx_bf16" in cpuinfo.read_text().split()
    except OSError:
        return False


def autocast_bf16(mixed_precision: str) -> bool:
    """Whether ``mixed_precision`` trains under bfloat16 autocast: ``bf16`` does, ``no`` does
    not, ``auto`` does where the CPU has AMX-BF16 (bench/train_speed.py compares the two;
    without AMX bfloat16 is slower). Refuses any other value."""
    if mixed_precision not in MIXED_PRECISION:
        raise ValueError(f"unknown --mixed-precision {mixed_precision!r}; choose from "
                         f"{', '.join(MIXED_PRECISION)}")
    return mixed_precision == "bf16" or (mixed_precision == "auto" and cpu_has_amx_bf16())
