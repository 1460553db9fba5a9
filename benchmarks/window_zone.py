"""The coupled window's generation zone under other settings: where the incident wave's height is made.

    NUMBA_NUM_THREADS=1 PYTHONPATH=. python benchmarks/window_zone.py --case kobe_T1.15_A50.5_h0.40 --dp 0.027 --rate 32

Runs `wavegym validate window`'s scene and window (``wavegym.validation.window.setup``) with the zone's
relaxation rate at full weight (``--rate``, per omega) and length (``--zone``, wavelengths) replaced, and
with elevation gauges at 0.02 and 0.25 L past the zone besides the check's own (0.5-1.4 L); the SPH
surface is also read inside the zone, at ten points s = 0.95 ... 0.05 (s = 1 at the inflow piston).
Prints, per point and gauge, the first harmonic against the linear tier over the steady window (and
the check's height, phase, mean level and separations for the gauges); ``--out`` keeps the record as npz.
Nothing is cached: each call runs.
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

#: gauges past the zone (L): the check's, and two nearer the zone's end
GAUGES_L = (0.02, 0.25, 0.5, 0.75, 1.0, 1.15, 1.4)
#: points inside the zone, s = 1 at the inflow piston, 0 at the inner edge
ZONE_S = (0.95, 0.85, 0.75, 0.65, 0.55, 0.45, 0.35, 0.25, 0.15, 0.05)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="kobe_T1.15_A50.5_h0.40")
    ap.add_argument("--dp", type=float, default=0.027)
    ap.add_argument("--rate", type=float, default=None, help="relaxation rate at full weight per omega")
    ap.add_argument("--zone", type=float, default=None, help="generation zone length in wavelengths")
    ap.add_argument("--out", default=None, help="npz of the records")
    a = ap.parse_args(argv)

    from wavegym import plan as planner
    from wavegym.models.linear import LinearTank
    from wavegym.probes import ELEVATION, Probe
    from wavegym.validation import window as check

    if a.rate is not None:
        planner.RELAXATION_RATE_PER_OMEGA = a.rate
    if a.zone is not None:
        planner.RELAXATION_WAVELENGTHS = a.zone
    check.GAUGES_L = GAUGES_L
    scene, p, base, gauges, _ = check.setup(a.case, a.dp, {})
    print(p.describe(), flush=True)
    model = planner.build_model(p, scene)
    c0 = time.process_time()
    model.settle()
    settle_cpu = time.process_time() - c0
    w, dt = p.window, scene.output.dt
    s = np.asarray(ZONE_S)
    x_local = (1.0 - s) * w.relaxation_length
    n = int(round(p.duration / dt))
    zone = np.full((n, s.size), np.nan)
    c0 = time.process_time()
    for j in range(n):
        model.advance((j + 1) * dt)
        if model.started:
            sph = model.sph
            sph._sort()  # the surface needs the cell list of the current positions
            zone[j] = [sph.solver.surface(float(x), sph._dz_probe) - scene.depth for x in x_local]
    cpu = time.process_time() - c0
    t, v = model.samples()
    ref = planner.build_model(planner.plan(scene, model="linear", duration=p.duration), scene)
    ref.advance(p.duration)
    tl, vl = ref.samples()
    lin = LinearTank([Probe(f"s{k}", ELEVATION, float(w.x_in + x)) for k, x in enumerate(x_local)], scene.depth,
                     output_dt=dt, motion=model.motion)
    lin.advance(p.duration)
    tz, vz = lin.samples()
    names = [q.name for q in scene.probes]
    ej = [names.index(q.name) for q in gauges]
    rec = {"t": t, "values": v[:, ej], "t_linear": tl, "values_linear": vl[:, ej], "names": [q.name for q in gauges],
           "x": [q.x for q in gauges], "meta": {"sph_start": model.sph_start, "particles": model.n_particles,
                                                "cpu_seconds": cpu, "settle_cpu_seconds": settle_cpu}}
    res = check.analyse_run(a.case, a.dp, {}, rec)
    T = scene.waves.period
    g1 = next(g for g in res["gauges"] if g["name"] == check.gauge_name(0.5))
    t0, t1 = g1["t_start"], g1["t_end"]
    tj = (np.arange(n) + 1) * dt
    print(f"rate {w.relaxation_rate * T / (2 * math.pi):g} omega, zone {w.relaxation_length:.3g} m; "
          f"first harmonic over {t0:.1f}-{t1:.1f} s")
    for k in range(s.size):
        za = check._harmonics(tj, zone[:, k], T, t0, t1)[0]
        zb = check._harmonics(tz, vz[:, k], T, t0, t1)[0]
        print(f"  zone s = {s[k]:.2f}: first harmonic / linear {abs(za) / abs(zb):.3f}")
    print("gauge  x past zone (L)  height %  phase / T  mean / H  first harmonic / linear  second (mm)")
    for g in res["gauges"]:
        print(f"  {g['name']}  {g['x_past_zone_L']:5.2f}  {g['height_error_pct']:+6.1f}  {g['phase_error_T']:+7.3f}"
              f"  {g['mean_level_over_H']:+7.3f}  {g['first_harmonic_ratio']:6.3f}  {1e3 * g['second_harmonic']:5.1f}")
    for r in res["reflection"]:
        print(f"  {r['method']} {', '.join(r['gauges'])}: kr {100 * r['kr']:.2f} %, incident / linear "
              f"{r['incident_ratio']:.3f}")
    print(f"CPU s: run {cpu:.0f}, settle {settle_cpu:.0f}; particles {model.n_particles:,}")
    if a.out:
        np.savez_compressed(a.out, t=t, values=v[:, ej], t_linear=tl, values_linear=vl[:, ej], zone_t=tj, zone=zone,
                            zone_linear=vz, zone_s=s, names=np.asarray(rec["names"]))


if __name__ == "__main__":
    main()
