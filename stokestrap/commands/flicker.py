"""``stokestrap flicker stack.tif --pixel-size UM --exposure-ms MS --out spectrum.csv [--plot spectrum.png]``:
bending rigidity and tension of one vesicle from its contour fluctuations (stokestrap.flicker).

Outputs are checked before any frame is read and written whole or not at all, as ``analyze``'s.
The CSV holds one row per contour mode q (power, error, contour noise, fitted model, used) and
the fit's results as comment lines at its top (``# kappa_kT = ...``).
"""
from __future__ import annotations

import argparse
import math
import warnings
from contextlib import ExitStack
from pathlib import Path

from .stack_options import api_error, check_outputs, written

API_TO_OPTION = (("exposure_ms:", "--exposure-ms:"), ("temperature_K:", "--temperature-k:"),
                 ("viscosity_pa_s:", "--viscosity:"), ("lam:", "--lam:"), ("q_min:", "--q-min:"),
                 ("q_max:", "--q-max:"), ("section_sigma_um:", "--section-sigma:"),
                 ("psf_sigma_um:", "--psf-sigma:"))     # pixel_size_um: stack_options.api_error


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..constants import MU_OUT_PA_S, TEMPERATURE_K
    p.add_argument("stack", help="TIFF / ImageJ / OME-TIFF time-lapse of one quasi-spherical vesicle at rest, "
                                 "focused on its equator")
    p.add_argument("--pixel-size", type=float, default=None, metavar="UM",
                   help="object-space pixel size in um (default: from the file's metadata)")
    p.add_argument("--exposure-ms", type=float, required=True, metavar="MS", help="camera integration time, ms")
    p.add_argument("--temperature-k", type=float, default=TEMPERATURE_K, metavar="K",
                   help=f"temperature, K (default {TEMPERATURE_K:g})")
    p.add_argument("--viscosity", type=float, default=MU_OUT_PA_S, metavar="PA_S",
                   help=f"outer-fluid viscosity, Pa s (default {MU_OUT_PA_S:g}, the paper's medium)")
    p.add_argument("--lam", type=float, default=1.0, help="inner/outer viscosity ratio (default 1)")
    p.add_argument("--section-sigma", type=float, default=0.0, metavar="UM",
                   help="Gaussian sigma of the optical section's axial weight, um (default 0: an ideal cut)")
    p.add_argument("--psf-sigma", type=float, default=0.0, metavar="UM",
                   help="lateral Gaussian sigma of the PSF, um (default 0; the pipeline's 1 px pre-blur is always included)")
    p.add_argument("--q-min", type=int, default=2, help="lowest fitted mode (default 2)")
    p.add_argument("--q-max", type=int, default=None, help="highest fitted mode (default: while above twice the contour noise)")
    p.add_argument("--out", required=True, help="spectrum table (.csv)")
    p.add_argument("--plot", default=None, metavar="PNG", help="also write the spectrum and its fit (PNG)")
    p.add_argument("--overwrite", action="store_true", help="replace existing --out / --plot files")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def interrupted(args: argparse.Namespace) -> str:
    return f"nothing was written ({args.out} is written only when the fit is done); run the same command again"


def _check(args: argparse.Namespace) -> list[Path]:
    src = Path(args.stack)
    if not src.is_file():
        raise ValueError(f"stack: no such file: {str(src)[:300]}")
    if args.pixel_size is not None and not (math.isfinite(args.pixel_size) and args.pixel_size > 0):
        raise ValueError(f"--pixel-size: must be a number > 0 (um), got {args.pixel_size}")
    outs = [("--out", Path(args.out), (".csv",))]
    if args.plot:
        outs.append(("--plot", Path(args.plot), (".png",)))
    return check_outputs(src, outs, args.overwrite)


def write_spectrum(result, out: Path) -> None:
    """The spectrum as CSV with the fit's results as leading '# key = value' lines, atomically."""
    from bisolver import files
    head = {"kappa_kT": result.kappa_kT, "kappa_kT_err": result.kappa_kT_err, "sigma_N_per_m": result.sigma,
            "sigma_N_per_m_err": result.sigma_err, "sigma_bar": result.sigma_bar,
            "sigma_bar_err": result.sigma_bar_err, "radius_um": result.radius_um, "q_min": result.q_fit[0],
            "q_max": result.q_fit[1], "frames": result.n_frames, "frames_used": result.n_used_frames,
            "reduced_chi2": result.reduced_chi2, "exposure_ms": result.exposure_ms,
            "temperature_K": result.temperature_K, "blur_um": result.blur_um}
    with files.atomic_write(out) as tmp:
        with open(tmp, "w") as fh:
            for k, v in head.items():
                fh.write(f"# {k} = {v:.6g}\n")
            result.spectrum.to_csv(fh, index=False)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from bisolver import files

    from stokestrap.imaging.flicker import flicker
    from stokestrap.imaging.stack import read_stack

    outputs = _check(args)

    def bar(it):
        return tqdm(it, desc="flicker", unit="frame", disable=args.no_progress, leave=False)

    with ExitStack() as held:
        for path in outputs:
            held.enter_context(files.WriteLock(path))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                frames, meta = read_stack(args.stack)
            px = args.pixel_size if args.pixel_size is not None else meta.pixel_size_um
            if px is None:
                raise ValueError("--pixel-size: the file has no pixel size in its metadata; give --pixel-size UM")
            result = flicker(frames, px, args.exposure_ms, args.temperature_k, viscosity_pa_s=args.viscosity,
                             lam=args.lam, section_sigma_um=args.section_sigma, psf_sigma_um=args.psf_sigma,
                             q_min=args.q_min, q_max=args.q_max, progress=bar)
        except ValueError as exc:
            msg = str(api_error(exc))
            for api, cli in API_TO_OPTION:
                if msg.startswith(api):
                    msg = cli + msg[len(api):]
            raise ValueError(msg) from None
        except OSError as exc:
            raise ValueError(f"stack: cannot read {args.stack} ({exc})") from None
        with written("--out", outputs[0]):
            write_spectrum(result, outputs[0])
        if args.plot:
            with written("--plot", args.plot):
                with files.atomic_write(Path(args.plot)) as tmp:
                    result.plot().savefig(tmp, dpi=120, format="png")
    print(f"flicker: {result.summary()}; wrote {args.out}" + (f" and {args.plot}" if args.plot else ""))
    return 0
