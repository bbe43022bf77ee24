"""read_stack: microscopy TIFF stacks (single/multi-page TIFF, ImageJ hyperstacks, OME-TIFF) as
(n, H, W) frames with the pixel size from the metadata (tifffile).

Pixel size, in order: OME PhysicalSizeX (with its unit); ImageJ XResolution (pixels per
``unit``, the ImageJ 'unit' field); plain TIFF XResolution with ResolutionUnit inch or cm
(72 or 1 pixels per inch are treated as "not set"). Channels: one channel is returned
(``channel``, default 0); all other non-YX axes (T, Z, ...) are flattened into frames in file
order (more than one such axis, e.g. T and Z, is said in ``meta.warnings``). Damaged files are
read as far as they can be: the chain of IFDs (one per page) is walked first; a damaged IFD
breaks it, and the file is then searched past the damage for the next valid IFD, so that the
pages after it are read too. When the series reader fails or the chain was broken, pages are
read one by one, unreadable ones are skipped, and every problem goes into ``meta.warnings``
(and a Python warning), tifffile's own complaints included. ``meta.frame_numbers`` and
``meta.pages`` keep each frame's place in the file (frame and TIFF page index), so that a
skipped page leaves a gap (``meta.missing_frames``) instead of renumbering the later frames.
"""
from __future__ import annotations

import logging
import math
import os
import struct
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tifffile

_UNIT_UM = {"micron": 1.0, "microns": 1.0, "um": 1.0, "µm": 1.0, "\u03bcm": 1.0, "\\u00B5m": 1.0,
            "nm": 1e-3, "nanometer": 1e-3, "mm": 1e3, "millimeter": 1e3, "cm": 1e4, "m": 1e6,
            "pm": 1e-6, "å": 1e-4, "angstrom": 1e-4}


@dataclass
class StackMeta:
    """What read_stack learnt about a file: pixel size (um, None if unknown), axes, warnings."""

    path: str
    pixel_size_um: float | None
    axes: str                       # axes of the stored series, e.g. "TCYX"; "" if read page-wise
    shape: tuple[int, ...]          # shape of the stored series (or of the pages read)
    channel: int | None             # channel returned (None: the file has no channel axis)
    n_channels: int
    kind: str                       # "ome" | "imagej" | "tiff"
    frame_interval_s: float | None = None
    warnings: list[str] = field(default_factory=list)
    frame_numbers: tuple[int, ...] = ()   # each returned frame's number in the file (() : 0..n-1)
    pages: tuple[int, ...] = ()           # the TIFF page (IFD index) each returned frame was read from
    missing_frames: tuple[int, ...] = ()  # frame numbers of the file that could not be read
    missing_pages: tuple[int, ...] = ()   # their TIFF pages
    flattened: str = ""                   # non-YX axes flattened into frames when more than one (e.g. "TZ")


class StackError(ValueError):
    """A file that cannot be read as an image stack; the message names the parameter."""


def _warn(meta_warnings: list[str], msg: str) -> None:
    meta_warnings.append(msg)
    warnings.warn(msg, RuntimeWarning, stacklevel=3)


def _ome_pixel_size(xml: str) -> float | None:
    try:
        root = ET.fromstring(xml)
    except ET.ParseError:
        return None
    for el in root.iter():
        if el.tag.endswith("Pixels") and "PhysicalSizeX" in el.attrib:
            v = float(el.attrib["PhysicalSizeX"])
            unit = el.attrib.get("PhysicalSizeXUnit", "µm")
            f = _UNIT_UM.get(unit.strip().lower(), _UNIT_UM.get(unit.strip()))
            return v * f if f is not None and v > 0 else None
    return None


def _tiff_pixel_size(page, ij: dict | None) -> float | None:
    tags = page.tags
    if "XResolution" not in tags:
        return None
    num, den = tags["XResolution"].value
    if not num or not den:
        return None
    ppu = num / den                                 # pixels per unit
    if ij is not None and ij.get("unit"):
        f = _UNIT_UM.get(str(ij["unit"]).strip().lower())
        return (f / ppu) if f is not None else None
    unit = int(tags["ResolutionUnit"].value) if "ResolutionUnit" in tags else 2
    if unit == 2 and ppu not in (72.0, 1.0):        # inch
        return 25400.0 / ppu
    if unit == 3:                                   # centimetre
        return 1e4 / ppu
    return None


# TIFF field types a tag may have (classic 1..13, BigTIFF 16..18)
_TIFF_TYPES = frozenset(range(1, 14)) | {16, 17, 18}
_IMAGE_WIDTH, _IMAGE_LENGTH, _STRIP_OFFSETS, _TILE_OFFSETS = 256, 257, 273, 324
_FIRST_TAGS = (254, 255, 256)          # NewSubfileType, SubfileType, ImageWidth: how an IFD starts
_SCAN_CHUNK = 1 << 24                  # bytes per read when searching a damaged file for IFDs


@dataclass
class _IFDChain:
    """Where the pages of a file are: IFD offset by page index, and what was damaged."""

    offsets: dict[int, int]                        # page index -> IFD offset (structurally sound)
    damage: list[tuple[int, int | None, str]]      # (page index, IFD offset or None, reason)

    @property
    def n_pages(self) -> int:
        return 1 + max([*self.offsets, *(d[0] for d in self.damage)], default=-1)


def _ifd_at(fh, offset: int, tiff, size: int, strict: bool = False) -> tuple[int | None, str]:
    """(offset of the next IFD (0: last), "") if a sound IFD starts at ``offset``, else (None, why).

    Sound: a tag count in 1..4096, the whole IFD inside the file, every entry of a known TIFF
    type, ImageWidth, ImageLength and strip or tile offsets present (strict, for a search in
    raw bytes: tags also in ascending order, as the TIFF specification requires)."""
    if not 8 <= offset < size:
        return None, f"offset {offset} outside the file"
    try:
        fh.seek(offset)
        n = struct.unpack(tiff.tagnoformat, fh.read(tiff.tagnosize))[0]
        if not 1 <= n <= 4096:
            return None, f"implausible tag count {n}"
        end = offset + tiff.tagnosize + n * tiff.tagsize + tiff.offsetsize
        if end > size:
            return None, "IFD runs past the end of the file"
        data = fh.read(n * tiff.tagsize + tiff.offsetsize)
    except (OSError, struct.error) as exc:
        return None, f"unreadable ({exc})"
    codes = []
    for k in range(n):
        code, typ = struct.unpack(tiff.byteorder + "HH", data[k * tiff.tagsize:k * tiff.tagsize + 4])
        if typ not in _TIFF_TYPES:
            return None, f"tag {code} has invalid type {typ}"
        codes.append(code)
    if strict and any(b <= a for a, b in zip(codes, codes[1:])):
        return None, "tags out of order"
    have = set(codes)
    if not ({_IMAGE_WIDTH, _IMAGE_LENGTH} <= have and have & {_STRIP_OFFSETS, _TILE_OFFSETS}):
        return None, "required tags missing (image size or data offsets)"
    nxt = struct.unpack(tiff.offsetformat, data[-tiff.offsetsize:])[0]
    return int(nxt), ""


def _search_ifd(fh, start: int, tiff, size: int) -> int | None:
    """Offset of the first sound IFD at or after ``start`` (raw search, vectorised), or None."""
    order = "<" if tiff.byteorder == "<" else ">"
    ns = tiff.tagnosize
    pos = start
    while pos < size - ns - 4:
        fh.seek(pos)
        buf = np.frombuffer(fh.read(min(_SCAN_CHUNK, size - pos)), dtype=np.uint8)
        if len(buf) < ns + 8:
            return None
        w = buf[:-1].astype(np.uint16)                 # the 16-bit word starting at every byte
        w = (w | (buf[1:].astype(np.uint16) << 8)) if order == "<" else ((w << 8) | buf[1:])
        m = len(w) - ns - 2
        count = w[ns - 2:ns - 2 + m] if order == ">" else w[:m]
        if ns == 8:                                    # BigTIFF: the count's upper 6 bytes are zero
            hi = w[2:2 + m] if order == "<" else w[:m]
            count = np.where(hi == 0, count, 0)
        first, typ = w[ns:ns + m], w[ns + 2:ns + 2 + m]
        cand = np.flatnonzero((count >= 3) & (count <= 4096) & np.isin(first, _FIRST_TAGS)
                              & (typ >= 1) & (typ <= 18))
        for c in cand:
            if _ifd_at(fh, pos + int(c), tiff, size, strict=True)[0] is not None:
                return pos + int(c)
        if pos + len(buf) >= size:
            return None
        pos += len(buf) - (ns + 8)                     # overlap: an IFD header across the boundary
    return None


def _ifd_chain(tf: tifffile.TiffFile) -> _IFDChain:
    """Walk the IFD chain from the first page; past a damaged IFD (or a broken link), search the
    file for the next sound one and go on from there. Pages found after damage are numbered by
    the spacing of the IFDs before it when that is regular (tifffile and ImageJ write evenly
    spaced pages), else as following the damaged one directly."""
    fh, tiff = tf.filehandle, tf.tiff
    size = fh.size
    offsets: dict[int, int] = {}
    damage: list[tuple[int, int | None, str]] = []
    index, offset = 0, tf.pages[0].offset
    seen: set[int] = set()
    while len(offsets) < 2 ** 20:
        nxt, why = _ifd_at(fh, offset, tiff, size) if offset not in seen else (None, "circular link")
        if nxt is not None:
            offsets[index] = offset
            seen.add(offset)
            if nxt == 0:
                break
            if not 8 <= nxt < size or nxt in seen:
                # the link to the next page is broken; that page may itself be sound
                damage.append((index, None, f"its link to the next page is invalid (offset {nxt})"))
                found, bad_index = _search_ifd(fh, offset + 2, tiff, size), index + 1
                known_bad = False
            else:
                index, offset = index + 1, nxt
                continue
        else:
            if index == 0:
                break                                  # the first page: tifffile has read it, or failed
            damage.append((index, offset, why))
            found, bad_index = _search_ifd(fh, offset + 2, tiff, size), index
            known_bad = True
        if found is None:
            break
        last = max(offsets)
        gaps = np.diff([offsets[k] for k in sorted(offsets)])[-4:]
        guess = last + 1 + (1 if known_bad else 0)
        regular = gaps[1:] if len(gaps) > 1 else gaps      # (the first page often holds more tags)
        if len(regular) and np.all(regular == regular[-1]) and regular[-1] > 0:
            guess = max(bad_index + (1 if known_bad else 0),
                        last + int(round((found - offsets[last]) / regular[-1])))
        for k in range(bad_index + (1 if known_bad else 0), guess):   # pages lost with no IFD found
            damage.append((k, None, "no IFD found for it"))
        index, offset = guess, found
    return _IFDChain(offsets, damage)


def _page_at(tf: tifffile.TiffFile, index: int, offset: int):
    """The page whose IFD is at ``offset`` (tifffile's own when its chain reaches it)."""
    if index < len(tf.pages):
        page = tf.pages[index]
        if getattr(page, "offset", None) == offset:
            return page
    tf.filehandle.seek(offset)
    return tifffile.TiffPage(tf, index=index)


def _pages_one_by_one(tf: tifffile.TiffFile, n_channels: int, channel: int, msgs: list[str],
                      n_images: int | None, chain: _IFDChain) -> tuple[np.ndarray, list[int], list[int]]:
    """(frames, their page indices, missing pages) of one channel, page by page over
    the IFD chain (damaged pages skipped, each with a warning)."""
    frames, pages, shape0 = [], [], None
    n_pages = chain.n_pages if not n_images else min(chain.n_pages, n_images)
    if n_images and n_images > chain.n_pages:
        _warn(msgs, f"the file should hold {n_images} images (ImageJ metadata) but only {chain.n_pages} "
                    f"pages were found")
        n_pages = n_images
    damaged = {d[0] for d in chain.damage}
    for i in range(n_pages):
        if n_channels > 1 and i % n_channels != channel:
            continue
        if i not in chain.offsets:
            if i not in damaged:
                _warn(msgs, f"page {i}: not found in the file; skipped")
            continue
        try:
            a = _page_at(tf, i, chain.offsets[i]).asarray()
        except Exception as exc:     # damaged IFD or data: keep what was read so far
            _warn(msgs, f"page {i}: unreadable ({type(exc).__name__}: {_clip(exc)}); skipped")
            continue
        a = np.squeeze(a)
        if shape0 is None:
            shape0 = a.shape
        if a.shape != shape0:
            _warn(msgs, f"page {i}: shape {a.shape} differs from page {pages[0] if pages else 0} {shape0}; skipped")
            continue
        frames.append(a)
        pages.append(i)
    if not frames:
        raise StackError("path: no readable image data in the file")
    step = n_channels if n_channels > 1 else 1
    wanted = [i for i in range(n_pages) if step == 1 or i % step == channel]
    read = set(pages)
    return np.stack(frames), pages, [i for i in wanted if i not in read]


def _clip(exc: BaseException, limit: int = 160) -> str:
    text = str(exc)
    return text if len(text) <= limit else text[:limit] + "..."


class _Collect(logging.Handler):
    """Keeps tifffile's log records (it reports damaged IFDs there) for meta.warnings."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        if len(self.messages) < 1000:
            self.messages.append(record.getMessage())
        else:
            self.messages[-1:] = [self.messages[-1]]   # count only (below)
        self.count = getattr(self, "count", 0) + 1


# read through bioio and its reader plugins (the optional extra [formats]); TIFF stays with tifffile
BIOIO_SUFFIXES = {".nd2": "bioio-nd2", ".czi": "bioio-czi", ".lif": "bioio-lif"}
READERS = ("tifffile", "bioio")


def read_stack(path, channel: int | None = None, reader: str | None = None) -> tuple[np.ndarray, StackMeta]:
    """Frames (n, H, W) of one channel of a microscopy file and its StackMeta.

    TIFF, ImageJ and OME-TIFF files are read by tifffile (with the damaged-file handling below);
    Nikon .nd2, Zeiss .czi and Leica .lif files by bioio and its reader plugins (``pip install
    'stokestrap[formats]'``), the pixel size from the file's metadata. reader: "tifffile" or
    "bioio" to choose (e.g. an OME-TIFF through bioio-ome-tiff); None (default): by the suffix.
    channel: index of the channel to return for multi-channel files (default 0).
    Raises ValueError naming ``path`` for a missing, empty, non-TIFF or non-image file and
    ``channel`` for a channel the file does not have (TypeError for a path that is not one).
    A damaged file is read as far as it can be; ``meta.warnings`` says what was lost, and
    ``meta.frame_numbers`` / ``meta.pages`` / ``meta.missing_frames`` where the frames are.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path: must be a file path (str or os.PathLike), got {type(path).__name__}")
    p = Path(os.fspath(path))
    if not p.is_file():
        raise StackError(f"path: no such file: {str(p)[:300]}")
    if p.stat().st_size == 0:
        raise StackError(f"path: file is empty: {p}")
    if channel is not None and (isinstance(channel, bool) or not isinstance(channel, (int, np.integer))
                                or channel < 0):
        raise StackError(f"channel: must be an integer >= 0, got {channel!r}"[:200])
    if reader is not None and reader not in READERS:
        raise StackError(f"reader: must be one of {', '.join(READERS)} or None, got {reader!r}"[:200])
    if reader == "bioio" or (reader is None and p.suffix.lower() in BIOIO_SUFFIXES):
        return _read_bioio(p, channel)
    log = logging.getLogger("tifffile")
    level, propagate = log.level, log.propagate
    collect = _Collect()
    log.setLevel(logging.WARNING)
    log.propagate = False               # its complaints go to meta.warnings, not to the terminal
    log.addHandler(collect)
    try:
        frames, meta = _read(p, channel)
    except StackError:
        raise
    except MemoryError:
        raise StackError(f"path: {p} does not fit in memory ({p.stat().st_size / 2 ** 30:.3g} GiB on disk)") from None
    except Exception as exc:      # anything else tifffile or numpy raise on a broken file: still bad input
        raise StackError(f"path: cannot read {p} ({type(exc).__name__}: {_clip(exc)})") from None
    finally:
        log.removeHandler(collect)
        log.setLevel(level)
        log.propagate = propagate
    if collect.messages:
        n = getattr(collect, "count", len(collect.messages))
        _warn(meta.warnings, f"tifffile reported {n} problem(s) reading the file, first: {collect.messages[0][:200]}")
    return frames, meta


def _read(p: Path, channel: int | None) -> tuple[np.ndarray, StackMeta]:
    msgs: list[str] = []
    try:
        tf = tifffile.TiffFile(p)
    except Exception as exc:
        raise StackError(f"path: not a readable TIFF file ({type(exc).__name__}: {_clip(exc)}): {p}") from None
    with tf:
        if len(tf.pages) == 0:
            raise StackError(f"path: TIFF file has no images: {p}")
        kind = "ome" if tf.is_ome else "imagej" if tf.is_imagej else "tiff"
        ij = tf.imagej_metadata if tf.is_imagej else None
        try:
            page0 = tf.pages[0]
            px = _ome_pixel_size(tf.ome_metadata) if tf.is_ome else None
            if px is None:
                px = _tiff_pixel_size(page0, ij)
        except Exception as exc:
            raise StackError(f"path: first image unreadable ({type(exc).__name__}: {_clip(exc)}): {p}") from None
        interval = None
        if ij is not None and ij.get("finterval"):
            interval = float(ij["finterval"])
        n_ch = int(ij.get("channels", 1)) if ij else 1
        n_images = int(ij.get("images", 0)) if ij else None
        chain = _ifd_chain(tf)
        for index, offset, why in chain.damage:
            where = f" at byte {offset}" if offset is not None else ""
            _warn(msgs, f"page {index}: damaged IFD{where} ({why})")
        if chain.damage and chain.offsets and max(chain.offsets) > min(d[0] for d in chain.damage):
            _warn(msgs, f"pages after the damage found again by searching the file (last page {max(chain.offsets)})")
        axes, shape = "", ()
        ch_sel = channel if channel is not None else 0
        pages: list[int] = []
        missing: list[int] = []
        missing_frames: list[int] = []
        flattened = ""
        try:
            series = tf.series
            s = series[0]
            axes, shape = s.axes, tuple(s.shape)
            same = [q for q in series if q.axes == s.axes and q.shape == s.shape and q.dtype == s.dtype]
            if len(series) > 1 and len(same) == len(series):        # pages written one by one
                arr = np.stack([q.asarray() for q in series])
                axes, shape = "I" + axes, (len(series),) + shape
            else:
                if len(series) > 1:
                    _warn(msgs, f"file holds {len(series)} different series; read series 0 only")
                arr = s.asarray()
            planes = int(np.prod([n for a, n in zip(axes, shape) if a not in "YXS"], dtype=np.int64))
            if chain.damage:
                _check_series(tf, arr, planes, max(chain.n_pages, n_images or 0), chain)
        except Exception as exc:
            if isinstance(exc, _ChainBroken):
                _warn(msgs, f"{exc}; reading pages one by one")
            else:
                _warn(msgs, f"series reader failed ({type(exc).__name__}: {_clip(exc)}); reading pages one by one")
            if n_ch > 1 and ch_sel >= n_ch:
                raise StackError(f"channel: file has {n_ch} channels, got {channel}") from None
            arr, pages, missing = _pages_one_by_one(tf, n_ch, ch_sel, msgs, n_images, chain)
            if n_ch > 1:
                _warn(msgs, f"returned channel {ch_sel} of {n_ch} from the pages that could be read")
            step = n_ch if n_ch > 1 else 1
            frame_numbers = [i // step for i in pages]
            missing_frames = [i // step for i in missing]
            if missing:
                _warn(msgs, f"frames {_ranges(missing_frames)} could not be read: the frame numbers (and "
                            f"times) of the others are those of the file, with a gap")
            axes = ""
            shape = arr.shape
        else:
            if chain.damage:
                _warn(msgs, "the series' image data were read whole despite the damaged IFD")
            plane_index = np.arange(planes).reshape([n for a, n in zip(axes, shape) if a not in "YXS"] or [1])
            lead = [a for a in axes if a not in "YXS"]
            if "C" in axes:
                ci = axes.index("C")
                n_ch = arr.shape[ci]
                if ch_sel >= n_ch:
                    raise StackError(f"channel: file has {n_ch} channels, got {channel}")
                arr = np.take(arr, ch_sel, axis=ci)
                plane_index = np.take(plane_index, ch_sel, axis=lead.index("C"))
                rest = axes.replace("C", "")
            else:
                n_ch = 1
                rest = axes
                if ch_sel > 0:
                    raise StackError(f"channel: file has no channel axis (one channel, 0), got {channel}")
            if "S" in rest:                          # RGB samples: average to grey
                si = rest.index("S")
                arr = arr.mean(axis=si)
                rest = rest.replace("S", "")
                _warn(msgs, "colour samples averaged to grey")
            if not rest.endswith("YX"):
                raise StackError(f"path: image axes {axes!r} have no trailing Y, X plane")
            sizes = [(a, n) for a, n in zip(rest[:-2], arr.shape[:-2]) if n > 1]
            if len(sizes) > 1:
                flattened = "".join(a for a, _ in sizes)
                inner = int(np.prod([n for _, n in sizes[1:]]))
                _warn(msgs, f"axes {axes!r}: {' x '.join(f'{a}={n}' for a, n in sizes)} planes flattened into "
                            f"{int(np.prod([n for _, n in sizes]))} frames in file order (frame = "
                            f"{sizes[0][0].lower()} * {inner} + ...); no frame times are given")
            pages = [int(i) for i in np.ravel(plane_index)]
            try:     # the series' own page list, when it has one page per plane (OME may reorder them)
                by_plane = [int(q.index) for q in s.pages] if len(series) == 1 and len(s.pages) == planes else None
            except Exception:
                by_plane = None
            if by_plane is not None:
                pages = [by_plane[i] for i in pages]
            frame_numbers = list(range(len(pages)))
    if arr.ndim < 2:
        raise StackError(f"path: image has wrong dimensions {arr.shape} (need H x W >= 8 x 8)")
    H, W = arr.shape[-2:]
    if H < 8 or W < 8:
        raise StackError(f"path: image has wrong dimensions {arr.shape} (need H x W >= 8 x 8)")
    frames = arr.reshape(-1, H, W)
    if len(pages) != len(frames):     # (a layout not foreseen above: say nothing rather than something wrong)
        pages, frame_numbers = list(range(len(frames))), list(range(len(frames)))
    if px is None:
        _warn(msgs, "pixel size not found in the metadata")
    elif not (math.isfinite(px) and 1e-4 < px < 1e4):
        _warn(msgs, f"implausible pixel size {px} um in the metadata; ignored")
        px = None
    meta = StackMeta(path=str(p), pixel_size_um=px, axes=axes, shape=tuple(shape),
                     channel=(ch_sel if n_ch > 1 else None), n_channels=n_ch, kind=kind,
                     frame_interval_s=interval, warnings=msgs, frame_numbers=tuple(frame_numbers),
                     pages=tuple(pages), missing_frames=tuple(missing_frames),
                     missing_pages=tuple(missing), flattened=flattened)
    return frames, meta


def _read_bioio(p: Path, channel: int | None) -> tuple[np.ndarray, StackMeta]:
    """One channel of the first scene through bioio (BioImage: dims T, C, Z, Y, X); T and Z
    flattened into frames in file order, as read_stack does for TIFF."""
    plugin = BIOIO_SUFFIXES.get(p.suffix.lower(), "a bioio reader plugin for this format")
    try:
        import bioio
        from bioio_base import exceptions as bioio_errors
    except ImportError:
        raise StackError(f"path: reading {p.suffix or 'this'} files needs bioio and {plugin}: "
                         f"pip install 'stokestrap[formats]': {p}") from None
    msgs: list[str] = []
    try:
        img = bioio.BioImage(p)
    except bioio_errors.UnsupportedFileFormatError:
        raise StackError(f"path: no installed bioio reader plugin reads {p.name} (install {plugin}, "
                         f"or pip install 'stokestrap[formats]')") from None
    except Exception as exc:
        raise StackError(f"path: not a readable {p.suffix or 'image'} file ({type(exc).__name__}: {_clip(exc)}): {p}") from None
    try:
        if len(img.scenes) > 1:
            _warn(msgs, f"file holds {len(img.scenes)} scenes ({', '.join(map(str, img.scenes[:5]))}"
                        f"{', ...' if len(img.scenes) > 5 else ''}); read the first only")
        dims = img.dims
        n_ch = int(dims.C) if "C" in dims.order else 1
        ch_sel = channel if channel is not None else 0
        if ch_sel >= n_ch:
            raise StackError(f"channel: file has {n_ch} channel{'s' if n_ch != 1 else ''}, got {channel}")
        order = "TZYXS" if "S" in dims.order and int(dims.S) > 1 else "TZYX"
        arr = np.asarray(img.get_image_data(order, C=ch_sel))
        if order.endswith("S"):
            arr = arr.mean(axis=-1)
            _warn(msgs, "colour samples averaged to grey")
        n_t, n_z = arr.shape[0], arr.shape[1]
        flattened = "TZ" if n_t > 1 and n_z > 1 else ""
        if flattened:
            _warn(msgs, f"axes 'TZYX': T={n_t} x Z={n_z} planes flattened into {n_t * n_z} frames in file order "
                        f"(frame = t * {n_z} + z); no frame times are given")
        kind = f"bioio:{type(img.reader).__module__.split('.')[0]}"
        px = img.physical_pixel_sizes.X            # um, by bioio's convention ...
        px = float(px) if px is not None and np.isfinite(px) and px > 0 else None
        if px is not None and "ome" in kind:       # ... which bioio-ome-tiff leaves in the file's unit
            unit = img.ome_metadata.images[img.current_scene_index].pixels.physical_size_x_unit
            f = _UNIT_UM.get(str(getattr(unit, "value", unit)).strip().lower())
            px = px * f if f is not None else None
        interval = None
        try:
            ti = img.time_interval
            if ti is not None:
                interval = float(ti.to("s").magnitude) if hasattr(ti, "to") else float(ti)
        except Exception:       # a plugin without (or with odd) time metadata: no frame times
            interval = None
        if interval is not None and not (np.isfinite(interval) and interval > 0):
            interval = None
        shape = tuple(int(n) for n in dims.shape)
    except StackError:
        raise
    except Exception as exc:
        raise StackError(f"path: cannot read the image data of {p} ({type(exc).__name__}: {_clip(exc)})") from None
    H, W = arr.shape[-2:]
    if H < 8 or W < 8:
        raise StackError(f"path: image has wrong dimensions {arr.shape} (need H x W >= 8 x 8)")
    frames = arr.reshape(-1, H, W)
    if px is None:
        _warn(msgs, "pixel size not found in the metadata")
    elif not 1e-4 < px < 1e4:
        _warn(msgs, f"implausible pixel size {px} um in the metadata; ignored")
        px = None
    n = len(frames)
    meta = StackMeta(path=str(p), pixel_size_um=px, axes=dims.order, shape=shape,
                     channel=(ch_sel if n_ch > 1 else None), n_channels=n_ch, kind=kind,
                     frame_interval_s=interval, warnings=msgs, frame_numbers=tuple(range(n)),
                     pages=tuple(range(n)), flattened=flattened)
    return frames, meta


def _check_series(tf: tifffile.TiffFile, arr: np.ndarray, planes: int, n_pages: int, chain: _IFDChain) -> None:
    """Raise _ChainBroken unless the series read from a damaged file holds every page and agrees
    with each page that can be read on its own (tifffile reads an ImageJ or shaped series as
    one contiguous block from the first page: right when the file is contiguous, garbage when
    it is not and the damaged IFD hid that)."""
    if planes < n_pages:
        raise _ChainBroken(f"the series holds {planes} of the {n_pages} pages")
    if planes == 0 or arr.size % planes:
        raise _ChainBroken(f"the series' data do not hold its {planes} planes")
    flat = arr.reshape(planes, -1)
    for index, offset in chain.offsets.items():
        try:
            page = np.asarray(_page_at(tf, index, offset).asarray()).reshape(-1)
        except Exception:
            continue
        if index >= planes or page.shape != flat[index].shape or not np.array_equal(page, flat[index]):
            raise _ChainBroken(f"the series' data differ from page {index} read on its own")


class _ChainBroken(Exception):
    """The series reader stopped at a damaged IFD: the pages after it are read one by one."""


def _ranges(numbers: list[int]) -> str:
    """[3, 4, 5, 9] -> "3-5, 9" (at most 10 runs, then the count)."""
    runs: list[list[int]] = []
    for n in sorted(numbers):
        if runs and n == runs[-1][1] + 1:
            runs[-1][1] = n
        else:
            runs.append([n, n])
    text = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in runs[:10])
    return text + (f", ... ({len(numbers)} in all)" if len(runs) > 10 else "")
