"""Datasets as de-distill wrote them before the wrist load joined the state."""

from pathlib import Path

import h5py

from de_distill.cli import main


def before_wrist_load(dataset: Path, work: Path) -> Path:
    """``dataset`` with an 8-component state: exported to HDF5, its proprio cut to the first
    eight components, imported back into ``work / "old"``."""
    h5 = work / "before_load.hdf5"
    assert main(["export", str(dataset), "--format", "hdf5", "--out", str(h5)]) == 0
    with h5py.File(h5, "r+") as f:
        for demo in f["data"].values():
            proprio = demo["obs/proprio"][:, :8]
            del demo["obs/proprio"]
            demo["obs"].create_dataset("proprio", data=proprio)
    assert main(["import", str(h5), "--out", str(work / "old")]) == 0
    return work / "old"
