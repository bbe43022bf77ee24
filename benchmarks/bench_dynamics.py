"""Benchmark of the boundary-integral dynamics (run: python benchmarks/bench_dynamics.py).

Sections (all by default except --laoe): time per step versus level for both schemes with a
breakdown, the largest stable fixed dt of each scheme (bisection on a perturbed vesicle at
rest), GMRES iterations with and without Wielandt deflation for lam != 1, and with --laoe the
full 10-cycle LAOE run (nu = 0.85, Ca = 28.8, De = 6.4, level 3) with its drift, after the
distribution of the step times over its first two cycles. Every ratio is measured in the
same run. Note the machine load (printed): timings on shared cores vary.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

import bisolver
from bisolver import SolverSettings, Stepper, simulate
from bisolver.surface.helfrich import bending_energy, bending_force_density
from bisolver.bie.membrane_operators import membrane_operators
from bisolver.bie.membrane_solver import MembraneSolver, membrane_solver
from bisolver.bie.layer_potentials import assemble_layers
from bisolver.blas_threads import single_threaded_blas


def _best(fn, repeat=3):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def step_times(levels=(2, 3, 4)):
    dtype = np.dtype(SolverSettings().single_layer_dtype).type   # S as the steps store it
    print(f"\n## Time per step (lam = 1, planar extension Ca = 5, nu = 0.9 spheroid, S in {dtype.__name__}), best of 3 [ms]")
    print(f"{'level':>5} {'N':>6} {'scheme':>14} {'step':>8} {'S assembly':>11} {'surface ops':>12} {'factorise':>10} {'solve':>7}")
    g = 5.0 * np.diag([1.0, -1.0, 0.0])
    for level in levels:
        v = bisolver.make_vesicle(0.9, level=level, relax=False)
        x, f = v.vertices, v.faces
        with single_threaded_blas():
            assemble_layers(x, f, False, single_layer_dtype=dtype)
            t_S = _best(lambda: assemble_layers(x, f, False, single_layer_dtype=dtype))
            S, _ = assemble_layers(x, f, False, single_layer_dtype=dtype)
            t_ops = _best(lambda: (membrane_operators(x, f), bending_force_density(x, f)))
            ops = membrane_operators(x, f)
            fb = bending_force_density(x, f)
            for scheme, dt in (("explicit", 0.0), ("semi-implicit", 1e-3), ("sbdf2", 1e-3)):
                t_fac = _best(lambda: MembraneSolver(S, None, 1.0, ops, x, dt), repeat=2)
                ms = MembraneSolver(S, None, 1.0, ops, x, dt)
                t_sol = _best(lambda: ms.solve(x @ g.T, fb))
                st = Stepper(v, 1.0, SolverSettings(scheme=scheme, adaptive=False, dt_initial=1e-4))
                st.step(g, 1.0)
                st.step(g, 1.0)   # sbdf2: the first step is Euler
                t_step = _best(lambda: st.step(g, 1.0), repeat=3)
                print(f"{level:>5} {len(x):>6} {scheme:>14} {1e3 * t_step:>8.1f} {1e3 * t_S:>11.1f} {1e3 * t_ops:>12.1f} "
                      f"{1e3 * t_fac:>10.1f} {1e3 * t_sol:>7.1f}")
    print("level 5 (10242 vertices) not run: the dense 3N x 3N single layer alone is 3.8 GB in float32 (7.5 GB in float64),"
          " and the LU of its 20484-unknown reduced system ~6 TFlop.")


def _stable(v, scheme, dt, steps=15):
    st = Stepper(v, 1.0, SolverSettings(scheme=scheme, adaptive=False, dt_initial=dt, relax_rate=0.0))
    W0 = bending_energy(st.state.vertices, st.faces)
    for _ in range(steps):
        try:
            st.step(np.zeros((3, 3)), 1e9)
        except (np.linalg.LinAlgError, ValueError, RuntimeError):
            return False
        W = bending_energy(st.state.vertices, st.faces)
        if not np.isfinite(W) or W > 1.5 * W0:
            return False
    return True


def stability(levels=(2, 3)):
    print("\n## Largest stable fixed dt (perturbed nu = 0.95 spheroid at rest, 15 steps, energy < 1.5 W0)")
    print(f"{'level':>5} {'explicit':>10} {'semi-implicit':>14} {'sbdf2':>8} {'ratio s-i':>9} {'ratio sbdf2':>11}")
    for level in levels:
        v = bisolver.make_vesicle(0.95, level=level, relax=False)
        rng = np.random.default_rng(0)
        v.vertices[:] = v.vertices + 0.003 * rng.normal(size=v.vertices.shape)
        res = {}
        for scheme in ("explicit", "semi-implicit", "sbdf2"):
            lo, hi = 1e-5, 10.0
            for _ in range(9):  # bisection in log dt
                mid = np.sqrt(lo * hi)
                if _stable(v, scheme, mid):
                    lo = mid
                else:
                    hi = mid
            res[scheme] = lo
        print(f"{level:>5} {res['explicit']:>10.2e} {res['semi-implicit']:>14.2e} {res['sbdf2']:>8.2e} "
              f"{res['semi-implicit'] / res['explicit']:>9.1f} {res['sbdf2'] / res['explicit']:>11.1f}")


def gmres_iterations(level=3):
    print(f"\n## GMRES iterations (level {level}, ellipsoid 1.25 x 1 x 0.8, planar extension + bending, rtol 1e-9)")
    print(f"{'lam':>6} {'deflated':>9} {'plain':>6}")
    x, f = bisolver.icosphere(level)
    x = x * np.array([1.25, 1.0, 0.8])
    S, K = assemble_layers(x, f, True)
    ops = membrane_operators(x, f)
    fb = bending_force_density(x, f)
    u = x @ np.diag([3.0, -3.0, 0.0]).T
    for lam in (0.01, 0.1, 10.0, 100.0):
        its = []
        for defl in (True, False):
            try:
                its.append(membrane_solver(S, K, lam, ops, x, deflate=defl, volume_border=False).solve(u, fb).iterations)
            except RuntimeError:
                its.append(">100")
        print(f"{lam:>6} {its[0]:>9} {its[1]:>6}")


def laoe_run(level=3, schemes=("sbdf2",)):
    print(f"\n## 10-cycle LAOE run: nu = 0.85, Ca = 28.8, De = 6.4, lam = 1, level {level}, tol 2e-4")
    t0 = time.perf_counter()
    v = bisolver.make_vesicle(0.85, level=level)
    t_relax = time.perf_counter() - t0
    for scheme in schemes:
        t0 = time.perf_counter()
        tr = simulate(v, bisolver.LAOE(28.8, 6.4), t_end=10 / 6.4, scheme=scheme, progress=True)
        wall = time.perf_counter() - t0
        dA, dV = tr.drift()
        print(f"{scheme}: relaxation {t_relax:.1f} s; run {wall:.1f} s, {tr.attrs['steps']} steps ({tr.attrs['rejected_steps']} rejected), "
              f"{1e3 * wall / tr.attrs['steps']:.0f} ms/step; area drift {dA:.1e}, volume drift {dV:.1e}, "
              f"min angle {tr.attrs['min_angle_deg']:.1f} deg, D in [{tr.D.min():+.3f}, {tr.D.max():+.3f}]", flush=True)


def laoe_step_distribution(level=3, cycles=2):
    """Wall time of every step (Stepper.step, no output) over the first cycles of the strong
    LAOE run: the mean hides that most steps are cheap and the fresh-LU ones are not."""
    print(f"\n## Step times of the strong LAOE run (first {cycles} cycles, level {level}, sbdf2, no output) [ms]")
    v = bisolver.make_vesicle(0.85, level=level)
    flow = bisolver.LAOE(28.8, 6.4)
    st = Stepper(v, 1.0, SolverSettings())
    st.step(flow.grad, 1e-3)   # compiles the kernels outside the timing
    st = Stepper(v, 1.0, SolverSettings())
    ts, fresh = [], []
    while st.state.t < cycles / 6.4 - 1e-12:
        before = st.state.factorization
        t0 = time.perf_counter()
        st.step(flow.grad, cycles / 6.4)
        ts.append(1e3 * (time.perf_counter() - t0))
        fresh.append(st.state.factorization is not before)   # this step factorised
    a, fresh = np.array(ts), np.array(fresh)
    print(f"{len(a)} steps: mean {a.mean():.1f}, median {np.median(a):.1f}, 10 % {np.percentile(a, 10):.1f}, "
          f"90 % {np.percentile(a, 90):.1f}, max {a.max():.1f}; steps under 50 ms: {np.mean(a < 50):.0%}")
    print(f"  {np.sum(~fresh)} steps with a lagged LU: median {np.median(a[~fresh]):.1f}, mean {a[~fresh].mean():.1f}; "
          f"{np.sum(fresh)} with a fresh LU: median {np.median(a[fresh]):.1f}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--laoe", action="store_true", help="also the 10-cycle LAOE run (tens of minutes)")
    p.add_argument("--levels", default="2,3,4", help="levels for the step timing")
    p.add_argument("--laoe-schemes", default="sbdf2", help="schemes of the 10-cycle run (comma-separated)")
    p.add_argument("--only-laoe", action="store_true", help="only the 10-cycle LAOE run")
    args = p.parse_args()
    from bisolver import _openblas_env
    from bisolver.blas_threads import factorisation_threads
    spin = "short" if _openblas_env.SHORT_SPIN else "default (0.1 s)"
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; OpenBLAS idle-thread spin {spin} "
          f"({_openblas_env.VARIABLE}={os.environ.get(_openblas_env.VARIABLE)}), LU on {factorisation_threads()} thread(s)")
    if not args.only_laoe:
        step_times(tuple(int(s) for s in args.levels.split(",")))
        stability()
        gmres_iterations()
    if args.laoe or args.only_laoe:
        laoe_step_distribution()
        laoe_run(schemes=tuple(args.laoe_schemes.split(",")))


if __name__ == "__main__":
    main()
