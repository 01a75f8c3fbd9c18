"""robomimic-style HDF5 interop: ``data/demo_i/{actions, states, rewards, dones, obs/...}``."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
from tqdm import tqdm

from de_distill import ENV_ID
from de_distill.datasets.features import (
    ACTION,
    DONE,
    PHYSICS,
    REWARD,
    STATE,
    SUCCESS,
    camera_key,
    camera_names,
    recording_features,
)
from de_distill.datasets.reading import open_dataset, read_episode
from de_distill.datasets.recording import DatasetWriter, is_dataset, read_metadata
from de_distill.locking import writes_output
from de_distill.sim.env import STATE_NAMES


@writes_output("export", lambda root, path, *_, **__: path)
def export_hdf5(root: Path, path: Path, progress: bool = True) -> Path:
    """Write the dataset as one robomimic-style HDF5 file (written aside, then renamed)."""
    ds = open_dataset(root)
    meta = read_metadata(Path(root))
    cameras = camera_names(ds.meta.features)
    path = Path(path)
    tmp = path.with_name(path.name + ".partial")
    with h5py.File(tmp, "w") as f:
        data = f.create_group("data")
        env_args = {"env_name": ENV_ID, "type": "mujoco",
                    "env_kwargs": {"sets": meta.get("sets"), "task": meta.get("task")},
                    "fps": ds.meta.fps, "de_distill": {k: v for k, v in meta.items()
                                                       if k != "episodes"}}
        data.attrs["env_args"] = json.dumps(env_args)
        total = 0
        episodes = meta.get("episodes", [])
        for ep in tqdm(range(ds.num_episodes), desc="export hdf5", disable=not progress):
            e = read_episode(ds, ep)
            demo = data.create_group(f"demo_{ep}")
            n = len(e["timestamp"])
            demo.attrs["num_samples"] = n
            demo.attrs["task"] = str(ds.meta.episodes[ep]["tasks"][0])
            if ep < len(episodes):
                demo.attrs["de_distill"] = json.dumps(episodes[ep])
            demo.create_dataset("actions", data=e[ACTION])
            if PHYSICS in e:
                demo.create_dataset("states", data=e[PHYSICS])
            for name, key in (("rewards", REWARD), ("dones", DONE), ("success", SUCCESS)):
                if key in e:
                    demo.create_dataset(name, data=e[key].reshape(n))
            obs = demo.create_group("obs")
            for cam in cameras:
                obs.create_dataset(f"{cam}_image", data=e[camera_key(cam)],
                                   compression="gzip", compression_opts=4)
            if STATE in e:
                obs.create_dataset("proprio", data=e[STATE])
            total += n
        data.attrs["total"] = total
    tmp.replace(path)
    return path


@writes_output("import", lambda path, out, **_: out)
def import_hdf5(path: Path, out: Path, *, use_videos: bool = False,
                progress: bool = True) -> Path:
    """Read a robomimic-style HDF5 file (ours or with the same layout) into a LeRobot dataset."""
    path, out = Path(path), Path(out)
    if not path.is_file():
        raise FileNotFoundError(f"HDF5 file {path} does not exist")
    if is_dataset(out):
        raise FileExistsError(f"{out} already holds a finished dataset; choose a new --out")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise ValueError(f"{path} is not a readable HDF5 file ({exc})") from None
    with f:
        if "data" not in f or not any(k.startswith("demo_") for k in f["data"]):
            raise ValueError(f"{path} has no data/demo_* groups (robomimic layout)")
        env_args = json.loads(f["data"].attrs.get("env_args", "{}"))
        demos = sorted(f["data"], key=lambda k: int(k.split("_")[1]))
        first = f["data"][demos[0]]
        cameras = [k[: -len("_image")] for k in first["obs"] if k.endswith("_image")]
        size = first["obs"][f"{cameras[0]}_image"].shape[1]
        physics = first["states"].shape[1] if "states" in first else 0
        features = recording_features(cameras, size, max(physics, 1), use_videos)
        if not physics:
            features.pop(PHYSICS)
        if "proprio" not in first["obs"]:
            features.pop(STATE)
        else:
            width = first["obs"]["proprio"].shape[1]  # 8: exported before the wrist load
            features[STATE] |= {"shape": (width,), "names": list(STATE_NAMES[:width])
                                if width <= len(STATE_NAMES) else None}
        writer = DatasetWriter(out, f"local/{out.name}", int(env_args.get("fps", 20)), features,
                               use_videos=use_videos)
        for name in tqdm(demos, desc="import hdf5", disable=not progress):
            demo = f["data"][name]
            n = int(demo.attrs.get("num_samples", len(demo["actions"])))
            frames = {ACTION: demo["actions"][:].astype(np.float32)}
            if physics:
                frames[PHYSICS] = demo["states"][:]
            if STATE in features:
                frames[STATE] = demo["obs"]["proprio"][:].astype(np.float32)
            for key, h5 in ((REWARD, "rewards"), (DONE, "dones"), (SUCCESS, "success")):
                values = demo[h5][:] if h5 in demo else np.zeros(n)
                frames[key] = values.reshape(n, 1).astype(features[key]["dtype"])
            for cam in cameras:
                frames[camera_key(cam)] = demo["obs"][f"{cam}_image"][:]
            meta = json.loads(demo.attrs.get("de_distill", "{}"))
            writer.add_episode(frames, str(demo.attrs.get("task", "stack red on blue")), meta)
        return writer.finish(env_args.get("de_distill", {}) | {"imported_from": str(path)})
