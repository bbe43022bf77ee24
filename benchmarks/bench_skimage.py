"""scikit-image against the pipeline's own steps (docs/imaging.md, "Why the pipeline does not
use scikit-image"): one ring's contour and D, and on the real confocal field p1 the blur,
ridge filters, circle Hough transform and region measurements. Needs scikit-image (not a
dependency of the project); the field part needs ../shared/data/real-guv/.

Run: python benchmarks/bench_skimage.py
"""
from pathlib import Path

import time, numpy as np, cv2
import bisolver, stokestrap
from skimage import filters, measure as skm, transform
from stokestrap.imaging.detect import detect_vesicles

def best(f, n=5):
    ts = []
    for _ in range(n):
        t = time.perf_counter(); out = f(); ts.append(time.perf_counter() - t)
    return min(ts) * 1e3, out

# 1. one rendered vesicle: our measure vs scikit-image iso-contours
v = bisolver.make_vesicle(nu=0.9, level=4, shape="prolate", relax=False)
ves = v.vertices * np.array([12, 9, 9]) / np.abs(v.vertices).max(axis=0)
cam = stokestrap.Camera(shape=(256, 256), pixel_size_um=0.16)
img = stokestrap.render_frame(ves, v.faces, cam, focal_z_um=0.0, rng=1).astype(np.float32)
D_true = (24 - 18) / (24 + 18)
ms_ours, m = best(lambda: stokestrap.measure(img, pixel_size_um=0.16))
print(f"measure (ours): {ms_ours:.1f} ms, D error {m.D - D_true:+.5f}")
sm = cv2.GaussianBlur(img, (0, 0), 1.0)
bg = np.median(sm); peak = sm.max()
for frac in (0.3, 0.5, 0.7):
    ms, cs = best(lambda: skm.find_contours(sm, bg + frac * (peak - bg)))
    c = max(cs, key=len)   # outer edge of the ring
    lx = (c[:, 1].max() - c[:, 1].min()); ly = (c[:, 0].max() - c[:, 0].min())
    print(f"find_contours at {frac:.0%}: {ms:.1f} ms, {len(cs)} contours, D error of the longest {(lx - ly) / (lx + ly) - D_true:+.5f}")
# 2. a real field: our detector and scikit-image equivalents
import tifffile
FIELD = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real-guv" / "confocal-field-p1.tif"
if not FIELD.exists():
    raise SystemExit(f"no {FIELD}: the field part is skipped")
frames, meta = stokestrap.read_stack(FIELD); f = frames[0].astype(np.float32); print("px", meta.pixel_size_um)

print("field", f.shape)
ms, det = best(lambda: detect_vesicles(f, pixel_size_um=0.24), n=3)
print(f"detect_vesicles: {ms:.0f} ms, {len(det)} vesicles")
ms, _ = best(lambda: cv2.GaussianBlur(f, (0, 0), 1.0)); ms2, _ = best(lambda: filters.gaussian(f, 1.0))
print(f"gaussian blur cv2 {ms:.2f} ms, skimage {ms2:.2f} ms")
ms, _ = best(lambda: filters.sato(f, sigmas=[1, 2], black_ridges=False), n=2)
print(f"skimage sato ridge filter (sigmas 1, 2): {ms:.0f} ms")
ms, _ = best(lambda: filters.meijering(f, sigmas=[1, 2], black_ridges=False), n=2)
print(f"skimage meijering: {ms:.0f} ms")
edges = cv2.Canny(cv2.normalize(f, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8), 30, 90) > 0
radii = np.arange(8, 60, 2)
ms, _ = best(lambda: transform.hough_circle(edges, radii), n=1)
print(f"skimage hough_circle over {len(radii)} radii: {ms:.0f} ms")
s8 = cv2.normalize(cv2.GaussianBlur(f, (0, 0), 1.0), None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
ms, _ = best(lambda: cv2.HoughCircles(s8, cv2.HOUGH_GRADIENT_ALT, dp=1.5, minDist=10, param1=100, param2=0.6, minRadius=8, maxRadius=60), n=3)
print(f"cv2 HoughCircles GRADIENT_ALT: {ms:.0f} ms")
lab = skm.label(~(s8 > np.percentile(s8, 80)))
ms, props = best(lambda: skm.regionprops(lab), n=3)
ms_s, _ = best(lambda: [p.solidity for p in skm.regionprops(lab)], n=1)
print(f"regionprops: {len(props)} regions, solidity of all {ms_s:.0f} ms")
ms, _ = best(lambda: cv2.connectedComponentsWithStats((~(s8 > np.percentile(s8, 80))).astype(np.uint8), connectivity=4))
print(f"cv2 connectedComponentsWithStats: {ms:.1f} ms")
