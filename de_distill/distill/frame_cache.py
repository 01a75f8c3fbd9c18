"""Decoded training frames, sampled batch by batch: in memory, or in a file on disk.

BC and self-imitation draw random frames of a dataset at every step. ``memory`` holds every
frame in one uint8 tensor; ``disk`` writes them once into flat files (frame after frame,
channels first) and reads each batch's frames with ``preadv``, so the process holds a batch
while the OS's page cache keeps what fits (no memory map: pages of a mapped file count
towards the process's resident memory). For the same indices both give the same batches, bit
for bit. A disk cache is built episode by episode (bounded memory), and an interrupted build
goes on where it stopped.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from de_distill.datasets.features import ACTION, STATE, camera_key
from de_distill.datasets.reading import read_episode
from de_distill.distill.choices import FRAME_CACHES

MEMORY_FRACTION = 0.5
"""``auto`` keeps the frames in memory when they take at most this share of available RAM."""


class NoRoomError(OSError):
    """The disk lacks room for a frame cache."""


class FlatFile:
    """Rows of one dtype and shape in a flat file, written and read by row index."""

    def __init__(self, path: Path, dtype: np.dtype, row_shape: tuple[int, ...],
                 rows: int) -> None:
        self.path, self.dtype, self.row_shape, self.rows = path, np.dtype(dtype), row_shape, rows
        self.row_bytes = int(np.prod(row_shape)) * self.dtype.itemsize
        self._fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        os.ftruncate(self._fd, rows * self.row_bytes)

    def __len__(self) -> int:
        return self.rows

    def write(self, start: int, rows: np.ndarray) -> None:
        data = np.ascontiguousarray(rows, dtype=self.dtype)
        view, offset = memoryview(data).cast("B"), start * self.row_bytes
        while view:  # pwrite may write less than asked
            written = os.pwrite(self._fd, view, offset)
            view, offset = view[written:], offset + written

    def read(self, indices: np.ndarray) -> np.ndarray:
        """The rows at ``indices``, in that order."""
        out = np.empty((len(indices), *self.row_shape), self.dtype)
        for row, index in zip(out, indices.tolist(), strict=True):
            if os.preadv(self._fd, [row], int(index) * self.row_bytes) != self.row_bytes:
                raise OSError(f"frame cache {self.path} is shorter than its index says; "
                              "delete it to rebuild")
        return out

    def sync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:  # closing twice is a no-op
            os.close(self._fd)
            self._fd = -1


def available_memory(meminfo: Path = Path("/proc/meminfo")) -> int:
    """Bytes of RAM the kernel says a new allocation can have (``MemAvailable``)."""
    for line in meminfo.read_text().splitlines():
        if line.startswith("MemAvailable:"):
            return int(line.split()[1]) * 1024
    raise OSError(f"{meminfo} has no MemAvailable line")


def choose_cache(kind: str, frame_bytes: int) -> str:
    """``memory`` or ``disk`` for ``kind`` (``auto``: memory when the frames take at most
    ``MEMORY_FRACTION`` of the available RAM)."""
    if kind not in FRAME_CACHES:
        raise ValueError(f"unknown --cache {kind!r}; choose from {', '.join(FRAME_CACHES)}")
    if kind != "auto":
        return kind
    return "memory" if frame_bytes <= MEMORY_FRACTION * available_memory() else "disk"


def _dataset_key(dataset, cameras: tuple[str, ...]) -> dict:
    """What a disk cache was built from: a cache of any other dataset or cameras is rebuilt."""
    info = (Path(dataset.root) / "meta" / "info.json").read_bytes()
    return {"dataset": str(Path(dataset.root).resolve()), "cameras": list(cameras),
            "frames": int(dataset.meta.total_frames),
            "info_sha256": hashlib.sha256(info).hexdigest()}


class FrameCache:
    """A dataset's frames for sampling: images uint8 (cams, 3, H, W), state and action
    float32, in segments (the dataset's frames, then each batch ``add`` appends)."""

    def __init__(self, segments: list[torch.Tensor | FlatFile], state: torch.Tensor,
                 action: torch.Tensor, directory: Path | None = None) -> None:
        self.segments = list(segments)
        self.offsets = [0, *np.cumsum([len(s) for s in segments]).tolist()]
        self.state, self.action = state.float(), action.float()
        self.directory = directory
        """Where a disk cache's files live (None: in memory)."""

    @classmethod
    def build(cls, dataset, cameras: tuple[str, ...], kind: str = "memory",
              directory: Path | None = None, progress: bool = False) -> FrameCache:
        """Decode every frame of ``dataset`` once; ``kind`` is memory, disk or auto, and a
        disk cache lives in ``directory`` (reused when it holds this dataset's frames)."""
        features = dataset.meta.features
        frame_shape = _frame_shape(dataset, cameras)
        frames = int(dataset.meta.total_frames)
        kind = choose_cache(kind, frames * int(np.prod(frame_shape)))
        dims = {STATE: features[STATE]["shape"][0], ACTION: features[ACTION]["shape"][0]}
        if kind == "memory":
            images = torch.empty((frames, *frame_shape), dtype=torch.uint8)
            columns = {name: np.empty((frames, dim), np.float32) for name, dim in dims.items()}
            for start, views, data in _episodes(dataset, cameras, 0, kind, progress):
                images[start:start + len(views)] = torch.from_numpy(views)
                for name, column in columns.items():
                    column[start:start + len(views)] = data[name]
            return cls([images], torch.from_numpy(columns[STATE]),
                       torch.from_numpy(columns[ACTION]))
        if directory is None:
            raise ValueError("a disk frame cache needs a directory")
        files = {"images": (np.uint8, frame_shape), STATE: (np.float32, (dims[STATE],)),
                 ACTION: (np.float32, (dims[ACTION],))}
        key = _dataset_key(dataset, cameras) | {"frame_shape": list(frame_shape)}
        done = _episodes_done(directory, key)
        _check_room(directory, files, frames)
        flat = {name: FlatFile(directory / f"{name}.u8", dtype, shape, frames)
                for name, (dtype, shape) in files.items()}
        for start, views, data in _episodes(dataset, cameras, done, kind, progress):
            flat["images"].write(start, views)
            for name in dims:
                flat[name].write(start, data[name])
            for file in flat.values():
                file.sync()
            done += 1
            _write_index(directory, key | {"episodes_done": done})
        columns = {}
        for name in dims:
            columns[name] = torch.from_numpy(flat[name].read(np.arange(frames)))
            flat[name].close()
        return cls([flat["images"]], columns[STATE], columns[ACTION], directory)

    @classmethod
    def build_many(cls, datasets: list, cameras: tuple[str, ...], kind: str = "memory",
                   directory: Path | None = None, progress: bool = False) -> FrameCache:
        """``build`` for several datasets, their frames one after another in one cache (as
        their merge would hold them); ``auto`` chooses for all of them together, and a disk
        cache keeps each dataset's files in a folder of its own within ``directory``."""
        if len(datasets) == 1:
            return cls.build(datasets[0], cameras, kind, directory, progress)
        frame_bytes = sum(int(ds.meta.total_frames) * int(np.prod(_frame_shape(ds, cameras)))
                          for ds in datasets)
        kind = choose_cache(kind, frame_bytes)
        if kind == "disk" and directory is None:
            raise ValueError("a disk frame cache needs a directory")
        parts = [cls.build(ds, cameras, kind, directory / f"dataset{k}" if directory else None,
                           progress) for k, ds in enumerate(datasets)]
        return cls([p.segments[0] for p in parts], torch.cat([p.state for p in parts]),
                   torch.cat([p.action for p in parts]), directory if kind == "disk" else None)

    @property
    def kind(self) -> str:
        return "memory" if self.directory is None else "disk"

    def add(self, images: np.ndarray, state: np.ndarray, action: np.ndarray) -> None:
        """Append frames (DAgger, self-imitation): images uint8 (n, cams, H, W, 3); a state
        wider than the cache's (today's, to a dataset recorded before the wrist load) keeps
        its leading components."""
        views = np.ascontiguousarray(images.transpose(0, 1, 4, 2, 3))
        if self.directory is None:
            segment: torch.Tensor | FlatFile = torch.from_numpy(views)
        else:
            segment = FlatFile(self.directory / f"added_{len(self.segments)}.u8", np.uint8,
                               views.shape[1:], len(views))
            segment.write(0, views)
        self.segments.append(segment)
        self.offsets.append(self.offsets[-1] + len(views))
        state = torch.from_numpy(state[:, :self.state.shape[1]]).float()
        self.state = torch.cat([self.state, state])
        self.action = torch.cat([self.action, torch.from_numpy(action).float()])

    def __len__(self) -> int:
        return self.offsets[-1]

    def images(self, idx: torch.Tensor) -> torch.Tensor:
        """The frames at ``idx``: uint8 (B, cams, 3, H, W)."""
        which = torch.searchsorted(torch.tensor(self.offsets[1:]), idx, right=True)
        first = self.segments[0]
        shape = first.shape[1:] if isinstance(first, torch.Tensor) else first.row_shape
        out = torch.empty((len(idx), *shape), dtype=torch.uint8)
        for k in torch.unique(which).tolist():
            rows = (which == k).nonzero().squeeze(1)
            local = idx[rows] - self.offsets[k]
            segment = self.segments[k]
            out[rows] = (segment[local] if isinstance(segment, torch.Tensor)
                         else torch.from_numpy(segment.read(local.numpy())))
        return out

    def close(self) -> None:
        """Close a disk cache's files (they stay, for a resumed run)."""
        for segment in self.segments:
            if isinstance(segment, FlatFile):
                segment.close()

    def remove(self) -> None:
        """Close and delete a disk cache's files: its run is done with them."""
        self.close()
        if self.directory is not None:
            shutil.rmtree(self.directory)


def _frame_shape(dataset, cameras: tuple[str, ...]) -> tuple[int, ...]:
    """One cached frame's shape: (cams, 3, H, W)."""
    h, w, _ = dataset.meta.features[camera_key(cameras[0])]["shape"]
    return len(cameras), 3, int(h), int(w)


def _episodes(dataset, cameras: tuple[str, ...], first: int, kind: str, progress: bool):
    """``(first frame, views uint8 (T, cams, 3, H, W), episode)`` of each episode from
    ``first`` on; checks the frames add up to what the metadata says."""
    start = sum(int(dataset.meta.episodes[ep]["length"]) for ep in range(first))
    for ep in tqdm(range(first, dataset.num_episodes), desc=f"frame cache ({kind})",
                   unit="episode", disable=not progress):
        data = read_episode(dataset, ep)
        views = np.stack([data[camera_key(c)] for c in cameras], axis=1).transpose(0, 1, 4, 2, 3)
        yield start, np.ascontiguousarray(views), data
        start += len(views)
    if start != dataset.meta.total_frames:
        raise ValueError(f"dataset {dataset.root} holds {start} frames but its metadata says "
                         f"{dataset.meta.total_frames}; restore it from a copy or collect it "
                         "again")


def _write_index(directory: Path, index: dict) -> None:
    tmp = directory / "index.json.tmp"
    tmp.write_text(json.dumps(index, indent=1))
    os.replace(tmp, directory / "index.json")


def _episodes_done(directory: Path, key: dict) -> int:
    """Episodes a disk cache in ``directory`` already holds of the dataset ``key`` names; a
    cache of anything else is deleted (``index.json`` is written after each episode)."""
    index = directory / "index.json"
    if index.is_file():
        saved = json.loads(index.read_text())
        done = saved.pop("episodes_done", 0)
        if saved == key:
            return done
    if directory.exists():
        shutil.rmtree(directory)
    directory.mkdir(parents=True)
    _write_index(directory, key | {"episodes_done": 0})
    return 0


def _check_room(directory: Path, files: dict, frames: int) -> None:
    """Refuse, before writing, a cache the disk has no room for (sparse files: what is
    allocated already counts as written)."""
    needed = sum(frames * int(np.prod(shape)) * np.dtype(dtype).itemsize
                 for dtype, shape in files.values())
    have = sum(f.stat().st_blocks * 512 for f in directory.glob("*.u8"))
    free = shutil.disk_usage(directory).free
    if needed - have > free:
        raise NoRoomError(f"the disk frame cache needs {(needed - have) / 1e9:.1f} GB more in "
                          f"{directory}, which has {free / 1e9:.1f} GB free; free disk space, "
                          "or pass --cache memory")
