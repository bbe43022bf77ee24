"""Output files that are safe against a second writer, an accidental overwrite and a crash.

Rules (README, "Files and exit codes"), shared by both packages' writers and commands:

* ``check_output_path``: before any work, an output's folder must exist, the path must not be a
  folder, and an existing file is refused unless the caller allows overwriting (or resuming).
* ``WriteLock``: one writer per file. An exclusive ``flock`` on ``<file>.lock``, held while the
  file is written and released when the process ends however it ends; a second writer is
  refused with the first one's process id. ``open_hdf5_for_writing`` also refuses a file that
  any other HDF5 program holds open: ``h5py.File(path, "w")`` would truncate it before HDF5
  notices its lock (measured: the first writer's file is left 0 bytes long).
* ``atomic_write``: a whole-file output (CSV, PNG) is written to a temporary file in the same
  folder and renamed into place, so that a reader never sees half a file and a crash leaves
  the old file (or none).
* ``uninterrupted``: a record's update (a row and its count, a checkpoint) is written whole:
  Ctrl-C and SIGTERM wait until it is (h5py replaces an attribute by deleting and re-creating
  it, and a checkpoint group the same way, so a signal in between left neither).
* ``label_axes``: the axes of a dataset named by HDF5 dimension scales, with ``units``, as
  netCDF-4 lays them out, so that ``xarray.open_dataset(path, engine="h5netcdf")`` gives named
  dimensions and units while h5py readers see the same datasets as before.
"""
from __future__ import annotations

import contextlib
import os
import signal
import threading
from pathlib import Path
from typing import Any, Iterator

import numpy as np

try:   # POSIX; elsewhere the lock degrades to nothing (the project runs on Linux)
    import fcntl
except ImportError:   # pragma: no cover
    fcntl = None


class OutputError(ValueError):
    """An output path that cannot be written as asked; the message names the option."""


class FileBusyError(OutputError):
    """The file is being written by another process."""


def check_output_path(path: str | os.PathLike, option: str = "--out", overwrite: bool = False,
                      resume: bool = False, suffixes: tuple[str, ...] | None = None) -> Path:
    """The output path, checked before any work starts: its folder exists, it is not a folder,
    its suffix is one of ``suffixes`` (if given), and it does not exist yet unless ``overwrite``
    or ``resume`` (which requires that it exists)."""
    p = Path(path)
    if p.is_dir():
        raise OutputError(f"{option}: {p} is a folder, not a file")
    if not p.parent.exists():
        raise OutputError(f"{option}: folder {p.parent} does not exist (create it first)")
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise OutputError(f"{option}: {p.name} must end in one of {', '.join(suffixes)}")
    if resume:
        if not p.exists():
            raise OutputError(f"{option}: {p} does not exist, nothing to --resume")
    elif p.exists() and not overwrite:
        raise OutputError(f"{option}: {p} exists; pass --overwrite to replace it"
                          + (" or --resume to continue it" if p.suffix.lower() in (".h5", ".hdf5") else ""))
    return p


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether two paths name the same file (an output must not be its own input)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return Path(a).resolve() == Path(b).resolve()


class WriteLock:
    """Exclusive lock of one writer on ``path`` (the file ``<path>.lock``, removed on release)."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.lock_path = self.path.with_name(self.path.name + ".lock")
        self._fd: int | None = None

    def acquire(self) -> "WriteLock":
        if fcntl is None or self._fd is not None:
            return self
        while True:
            fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 64).decode(errors="replace").strip() or "?"
                os.close(fd)
                raise FileBusyError(f"{self.path} is being written by another process (pid {holder}); "
                                    f"wait for it to finish or write elsewhere") from None
            # the holder before us may have removed the lock file after we opened it: then ours
            # is a lock on a deleted file, and the next writer would not see it; start over
            try:
                same = os.fstat(fd).st_ino == os.stat(self.lock_path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is None:
            return
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.lock_path)
        os.close(self._fd)   # (closing releases the flock)
        self._fd = None

    def __enter__(self) -> "WriteLock":
        return self.acquire()

    def __exit__(self, *exc: Any) -> None:
        self.release()


def open_hdf5_for_writing(path: str | os.PathLike, mode: str) -> tuple[Any, WriteLock]:
    """(h5py.File, its WriteLock) for writing ``path``: mode "w" (a new file, replacing an old
    one) or "a" (continue one). Raises FileBusyError if another process writes it or any other
    HDF5 program holds it open, before anything in it is touched."""
    import h5py
    if mode not in ("w", "a"):
        raise ValueError(f"mode must be 'w' or 'a', got {mode!r}")
    lock = WriteLock(path).acquire()
    try:
        p = Path(path)
        if p.exists():
            try:   # r+ takes HDF5's lock without truncating: it fails if anyone holds the file
                h5py.File(p, "r+").close()
            except OSError as exc:
                if "lock" in str(exc).lower():
                    raise FileBusyError(f"{p} is open in another program (HDF5 file lock); close it "
                                        "there or write elsewhere") from None
                if mode == "a":
                    raise OutputError(f"{p} is not a readable HDF5 file ({exc})") from None
        return h5py.File(p, mode), lock
    except BaseException:
        lock.release()
        raise


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path in the folder of ``path``; on success it is renamed onto ``path``
    (atomically), on failure removed."""
    p = Path(path)
    tmp = p.with_name(f".{p.stem}.{os.getpid()}.partial{p.suffix}")
    try:
        yield tmp
        os.replace(tmp, p)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


@contextlib.contextmanager
def uninterrupted() -> Iterator[None]:
    """SIGINT and SIGTERM held back while the block runs, then delivered (so the block's file
    update is whole). In the main thread only (where Python runs signal handlers); a signal
    whose handler was not set from Python is left alone."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(sig)
        if callable(handler):
            previous[sig] = signal.signal(sig, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for sig in dict.fromkeys(held):
            signal.raise_signal(sig)


def hdf5_attribute(value: Any) -> Any:
    """A value as an HDF5 attribute: numbers and strings as they are, None as "None", a bool
    as 0/1, anything else as JSON."""
    import json
    if value is None:
        return "None"
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (int, float, str, np.integer, np.floating)):
        return value
    return json.dumps(value, default=str)


def dimension_scale(group: Any, name: str, values: Any = None) -> Any:
    """The dimension scale ``name`` in ``group``: an existing dataset made a scale, or a new one
    holding ``values`` (labels as strings, or numbers)."""
    import h5py
    import numpy as np
    if name not in group:
        vals = list(values)
        if vals and isinstance(vals[0], str):
            group.create_dataset(name, data=np.array(vals, dtype=object), dtype=h5py.string_dtype())
        else:
            group.create_dataset(name, data=np.asarray(vals))
    ds = group[name]
    if not ds.is_scale:
        ds.make_scale(name)
    return ds


def label_axes(group: Any, name: str, dims: tuple[str | None, ...], coords: dict[str, Any] | None = None,
               attrs: dict[str, str] | None = None) -> None:
    """Attach to each axis of dataset ``group[name]`` the dimension scale named in ``dims`` (None:
    leave the axis), made from ``coords[dim]`` or 0..n-1 when ``group`` has no such dataset yet,
    and set ``attrs`` (e.g. units, long_name). Idempotent; the dataset's values are untouched."""
    d = group[name]
    for axis, dim in enumerate(dims):
        if dim is None or dim == name:
            continue
        scale = dimension_scale(group, dim, (coords or {}).get(dim, range(d.shape[axis])))
        if not any(s == scale for s in d.dims[axis]):
            d.dims[axis].attach_scale(scale)
    for k, v in (attrs or {}).items():
        if k not in d.attrs or d.attrs[k] != v:
            d.attrs[k] = v


class HDF5Table:
    """Equal-length float64 series in an HDF5 file, grown one row at a time by one writer.

    ``columns``: name -> trailing shape (() for a scalar series); each becomes a root dataset
    (n,) + shape, chunked by 256 rows. The root attribute ``n_rows`` counts the complete rows
    (a reader of a killed run reads that many), ``package_version`` names the writer. mode "w"
    starts a new file, "a" continues one (its datasets are created if missing). The file is
    flushed every ``flush_every`` rows and on ``flush``/``close``.
    """

    def __init__(self, path: str | os.PathLike, columns: dict[str, tuple[int, ...]], mode: str = "w",
                 version: str = "", flush_every: int = 1) -> None:
        self.path = Path(path)
        self.columns = dict(columns)
        self.flush_every = max(1, int(flush_every))
        self.h, self._lock = open_hdf5_for_writing(self.path, mode)
        h = self.h
        if mode == "w" or "n_rows" not in h.attrs:
            h.attrs["n_rows"] = 0
            h.attrs["package_version"] = version
        self.n = int(h.attrs["n_rows"])
        for name, trailing in self.columns.items():   # a continued file from an older version may lack some
            if name not in h:
                h.create_dataset(name, shape=(self.n,) + tuple(trailing), maxshape=(None,) + tuple(trailing),
                                 dtype="f8", chunks=(256,) + tuple(trailing), fillvalue=np.nan)

    def append(self, row: dict[str, Any]) -> None:
        """Add one row (a value for every column); n_rows follows (``uninterrupted``)."""
        h, n = self.h, self.n
        with uninterrupted():
            for name in self.columns:
                d = h[name]
                d.resize((n + 1,) + d.shape[1:])
                d[n] = row[name]
            self.n = n + 1
            h.attrs["n_rows"] = self.n
            if self.n % self.flush_every == 0:
                h.flush()

    def truncate(self, n_rows: int) -> None:
        """Drop the rows after ``n_rows`` (e.g. those written after the last checkpoint)."""
        if not 0 <= n_rows <= self.n:
            raise ValueError(f"n_rows must be in 0..{self.n}, got {n_rows}")
        with uninterrupted():
            for name in self.columns:
                d = self.h[name]
                d.resize((n_rows,) + d.shape[1:])
            self.n = n_rows
            self.h.attrs["n_rows"] = n_rows

    def label(self, index: str, dims: dict[str, tuple[str, ...]] | None = None, coords: dict[str, Any] | None = None,
              attrs: dict[str, dict[str, str]] | None = None) -> None:
        """Name every column's axes for netCDF-4 readers (xarray): the ``index`` column becomes
        the scale of axis 0, ``dims[column]`` names its trailing axes (scales from ``coords``
        labels, or 0..n-1), ``attrs[column]`` (units, long_name) become its attributes."""
        dimension_scale(self.h, index)
        for name, trailing in self.columns.items():
            label_axes(self.h, name, (index,) + tuple((dims or {}).get(name, (None,) * len(trailing))), coords,
                       (attrs or {}).get(name))
        self.h.flush()

    def set_attributes(self, attrs: dict[str, Any]) -> None:
        """Root attributes (``hdf5_attribute`` encoding)."""
        with uninterrupted():
            for k, v in attrs.items():
                self.h.attrs[k] = hdf5_attribute(v)

    def flush(self) -> None:
        self.h.flush()

    def close(self) -> None:
        if self.h.id.valid:
            self.h.flush()
            self.h.close()
        self._lock.release()

    def __enter__(self) -> "HDF5Table":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
