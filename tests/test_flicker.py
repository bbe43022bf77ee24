"""Flicker spectroscopy closed on the twin: fluctuating vesicles rendered by the synthetic camera,
kappa and sigma recovered by stokestrap.flicker; the thermal scene effect; the command line."""
import json
import subprocess
import sys

import numpy as np
import pytest

import stokestrap
from stokestrap.cli import main as cli

KAPPA = 22.3


def _stack(n=200, **kw):
    R = kw.get("radius_um", 8.0)
    side = int(2.4 * R / 0.16) + 24
    cam = stokestrap.Camera(shape=(side, side), sectioning="confocal",
                            **({"membrane_photons_per_um2_s": kw.pop("photons")} if "photons" in kw else {}))
    return stokestrap.synthetic_flicker_stack(n, camera=cam, **kw)


def _fit(frames, truth, **kw):
    return stokestrap.flicker(frames, 0.16, truth.exposure_ms, truth.temperature_K,
                              section_sigma_um=truth.section_sigma_um, psf_sigma_um=truth.psf_sigma_um, **kw)


@pytest.mark.parametrize("radius_um, exposure_ms, photons, sigma_bar, seed", [
    (6.0, 30.0, 1.5e6, 50.0, 1),        # small vesicle, long exposure (x = Gamma tau ~ 1 at q 20)
    (8.0, 10.0, 1.5e6, 200.0, 2),       # tenser
    (12.0, 5.0, 3e5, 20.0, 3),          # large, short exposure, 10x fewer photons per frame
])
def test_kappa_recovered_from_rendered_frames(radius_um, exposure_ms, photons, sigma_bar, seed):
    frames, truth = _stack(radius_um=radius_um, exposure_ms=exposure_ms, photons=photons, sigma_bar=sigma_bar,
                           seed=seed)
    res = _fit(frames, truth)
    assert abs(res.kappa_kT / KAPPA - 1) < 0.10                      # the bound
    assert abs(res.kappa_kT - KAPPA) < 3 * res.kappa_kT_err + 0.05 * KAPPA
    assert abs(res.sigma_bar - sigma_bar) < 2.5 * res.sigma_bar_err   # within its stated uncertainty
    assert abs(res.sigma / truth.sigma_N_per_m - res.sigma_bar / sigma_bar) < 1e-6 + 0.1 * abs(res.sigma_bar / sigma_bar)
    assert res.q_fit[1] >= 12 and res.n_used_frames == 200
    assert 0.2 < res.reduced_chi2 < 2.5               # the stated errors fit the scatter (33 dof)
    assert abs(res.radius_um / radius_um - 1) < 0.01


def test_the_exposure_correction_is_what_makes_long_exposures_right():
    frames, truth = _stack(radius_um=6.0, exposure_ms=100.0, seed=4)
    right = _fit(frames, truth)
    naive = stokestrap.flicker(frames, 0.16, 0.0, section_sigma_um=truth.section_sigma_um,
                               psf_sigma_um=truth.psf_sigma_um)
    assert abs(right.kappa_kT / KAPPA - 1) < 0.10
    assert naive.kappa_kT / KAPPA - 1 > 0.15          # averaging hides the fast modes: looks stiffer


def test_the_optical_section_and_blur_matter_at_high_q():
    """Without the section and blur in the model the high modes look damped and kappa too stiff."""
    frames, truth = _stack(radius_um=8.0, exposure_ms=10.0, seed=5)
    naive = stokestrap.flicker(frames, 0.16, truth.exposure_ms, q_max=30)
    right = _fit(frames, truth, q_max=30)
    assert abs(right.kappa_kT / KAPPA - 1) < 0.10 and naive.kappa_kT / KAPPA - 1 > 0.2


def test_flicker_refuses_bad_input_naming_it():
    frames, truth = _stack(n=20, radius_um=6.0, seed=6)
    for kw, name in [(dict(exposure_ms=-1.0), "exposure_ms"), (dict(temperature_K=5.0), "temperature_K"),
                     (dict(q_max=3), "q_max"), (dict(viscosity_pa_s=0.0), "viscosity_pa_s")]:
        args = dict(exposure_ms=10.0) | kw
        with pytest.raises(ValueError, match=name):
            stokestrap.flicker(frames, 0.16, **args)
    with pytest.raises(ValueError, match="16 frames"):
        stokestrap.flicker(frames[:5], 0.16, 10.0)
    with pytest.raises(ValueError, match="no frame"):
        stokestrap.flicker(np.zeros((20, 64, 64), np.uint16), 0.16, 10.0)
    with pytest.raises(ValueError, match="exposure_ms"):
        stokestrap.synthetic_flicker_stack(5, exposure_ms=0.0)


def test_flicker_command_writes_the_spectrum_and_plot(tmp_path, capsys):
    import tifffile
    frames, truth = _stack(n=60, radius_um=6.0, seed=7)
    tif = tmp_path / "flick.tif"
    tifffile.imwrite(tif, frames, imagej=True, resolution=(1 / 0.16, 1 / 0.16), metadata={"unit": "um", "axes": "TYX"})
    out, png = tmp_path / "spectrum.csv", tmp_path / "spectrum.png"
    rc = cli(["flicker", str(tif), "--exposure-ms", "10", "--section-sigma", f"{truth.section_sigma_um}",
              "--psf-sigma", f"{truth.psf_sigma_um}", "--out", str(out), "--plot", str(png), "--no-progress"])
    assert rc == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith("flicker: kappa = ") and str(out) in line
    head = dict(l[2:].split(" = ") for l in out.read_text().splitlines() if l.startswith("# "))
    assert abs(float(head["kappa_kT"]) / KAPPA - 1) < 0.2           # 60 frames
    import pandas as pd
    table = pd.read_csv(out, comment="#")
    assert list(table.columns) == ["q", "power", "power_err", "noise", "model", "used"] and table["used"].any()
    assert png.stat().st_size > 10000
    # bad input: exit 2, parameter named, nothing written
    bad = tmp_path / "bad.csv"
    assert cli(["flicker", str(tif), "--exposure-ms", "-2", "--out", str(bad)]) == 2
    assert "--exposure-ms" in capsys.readouterr().err and not bad.exists()
    assert cli(["flicker", str(tif), "--exposure-ms", "10", "--out", str(out)]) == 2     # exists, no --overwrite
    assert "--out" in capsys.readouterr().err


def test_thermal_scene_fluctuates_at_rest_and_costs_nothing_when_off(tmp_path):
    on = stokestrap.Scene.from_dict({"vesicle": {"model": "quasi-spherical", "radius_um": 5.0, "nu": 0.98},
                                     "protocol": {"Ca": 5.0, "De": 5.0, "cycles": 0.5, "equilibration_s": 1.0},
                                     "effects": {"thermal": True}})
    assert on.needs()["thermal_fluctuations"]
    res = stokestrap.run_experiment(on, out=tmp_path / "on.h5")
    from stokestrap.experiment import read_experiment
    rec = read_experiment(tmp_path / "on.h5")
    rest = rec["t_s"] < 0
    assert np.std(rec["D_true"][rest]) > 1e-3                        # fluctuates during equilibration
    assert res.metrics["trapped"]
    with pytest.raises(Exception, match="effects.thermal"):
        stokestrap.Scene.from_dict({"vesicle": {"model": "bi"}, "effects": {"thermal": True}})
    code = """
import sys, json, stokestrap
s = stokestrap.Scene.from_dict({"vesicle": {"model": "quasi-spherical", "nu": 0.98},
    "protocol": {"Ca": 5.0, "De": 5.0, "cycles": 0.25, "equilibration_s": 0.0}})
r = stokestrap.run_experiment(s)
print(json.dumps(sorted(m for m in sys.modules if m.startswith(("bisolver.analysis.fluctuating",
      "bisolver.analysis.thermal", "bisolver.surface.spherical_grid")))))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []
