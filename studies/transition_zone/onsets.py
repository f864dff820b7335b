#!/usr/bin/env python3
"""The onset of motion of the upright filament (kappa0 = 0) with a zone at its base (FilamentParams
profiles; docs/model.md): for each zone (length, k, b) the follower force at which the rightmost
eigenvalue of each plane's bending crosses the imaginary axis (the dense spectrum of the steady state,
by the secant method to |Re lambda| < 1e-7 /tau), in-plane (rotations about y: bending in the (x, z)
plane, the one b leaves alone) and off-plane, and which goes first. Then a compliant base (-fil_base
spring, pinned): the onset against the spring's stiffness, and the state an IVP at 1.3 times the onset
settles into (fila sweep's classifier). Writes OUT/onsets.json, the tables in OUT/README.md and
OUT/onset.png.

  python studies/transition_zone/onsets.py OUT"""
import json
import sys
import time
from pathlib import Path

import numpy as np

import fila_petsc
from fila_petsc.model.params import FilamentParams, base_zone

N = 20
LENGTHS = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0)
STIFFNESS = (0.5, 2.0, 4.0, 1e6)     # k, with b = 1 (1e6: a rigid zone)
ANISOTROPY = (1.5, 2.0, 4.0)         # b, with k = 1
UNIFORM = 35.275                     # one uniform filament's onset (its double Hopf point)
SPRINGS = (1000.0, 100.0, 10.0, 1.0, 0.1)   # the base spring's stiffness, K_B/L


def rightmost(p, plane):
    """The rightmost eigenvalue (1/tau) of the upright state's bending in `plane` (in: rotations about y
    carry most of its vector; off: the others; both: any)."""
    s = fila_petsc.steady(p, init="upright", spectrum=fila_petsc.SpectrumSettings(method="dense", nev=p.ndof))
    lam, share = s.eigenvalues, np.asarray(s.spectrum["in_plane_fraction"])
    pick = share > 0.5 if plane == "in" else share < 0.5 if plane == "off" else np.ones(len(lam), bool)
    V = s.eigenvectors.reshape(N - 1, 3, -1)
    twist = np.sum(np.abs(V[:, 2]) ** 2, axis=0) > 0.5
    # a pinned joint's free turning of the straight filament about it, neutral at every f: every segment
    # turned alike (its vector's share in the segments' common rotation)
    turning = (N - 1) * np.sum(np.abs(V.mean(axis=0)) ** 2, axis=0) > 0.99 * np.sum(np.abs(V) ** 2, axis=(0, 1))
    lam = lam[pick & ~twist & ~(turning & (np.abs(lam) < 1e-6))]
    return lam[np.argmax(lam.real)]


def onset(p, plane, f0, f1, tol=1e-7):
    """(f, Im lambda there) where `plane`'s rightmost eigenvalue crosses zero (secant)."""
    g0, g1 = rightmost(p.with_(f=f0), plane), rightmost(p.with_(f=f1), plane)
    for _ in range(30):
        if abs(g1.real) <= tol:
            return f1, abs(g1.imag)
        f0, f1, g0 = f1, f1 - g1.real * (f1 - f0) / (g1.real - g0.real), g1
        g1 = rightmost(p.with_(f=f1), plane)
    raise RuntimeError(f"{plane}-plane onset of {p}: the secant did not converge")


def zone_params(length, k=1.0, b=1.0):
    stiffness, beta = base_zone(N, length, k, b)
    return FilamentParams(N=N, stiffness_profile=stiffness, beta_profile=beta)


def main(out):
    out = Path(out)
    t0 = time.perf_counter()
    rows = []
    for k in STIFFNESS:                              # isotropic zones: both planes alike
        for length in LENGTHS[:-1] if k == STIFFNESS[-1] else LENGTHS:      # a wholly rigid filament stays
            guess = UNIFORM / (1 - length * (1 - 1 / k)) ** 2 if length < 1 else UNIFORM * k
            f, omega = onset(zone_params(length, k=k), "both", 0.9 * guess, 1.1 * guess)
            rows.append({"length": length, "k": k, "b": 1.0, "in": f, "off": f, "frequency": omega, "first": "both"})
            print(f"k = {k:g}, length {length:g} L: f* = {f:.4f} ({time.perf_counter() - t0:.0f} s)", flush=True)
    for b in ANISOTROPY:                             # anisotropic zones: the off-plane bending stiffer
        for length in LENGTHS:
            p = zone_params(length, b=b)
            f_in, w_in = onset(p, "in", 33.0, 37.0)
            f_off, w_off = onset(p, "off", UNIFORM * (1 + length * (b - 1)) * 0.95, UNIFORM * (1 + length * (b - 1)) * 1.05)
            rows.append({"length": length, "k": 1.0, "b": b, "in": f_in, "off": f_off, "frequency": w_in,
                         "first": "in-plane" if f_in < f_off else "off-plane"})
            print(f"b = {b:g}, length {length:g} L: in-plane {f_in:.4f}, off-plane {f_off:.4f} "
                  f"({time.perf_counter() - t0:.0f} s)", flush=True)
    bases = []
    for base, stiffness in [("clamped", 1.0)] + [("spring", s) for s in SPRINGS] + [("pinned", 1.0)]:
        p = FilamentParams(N=N, base=base, base_stiffness=stiffness)
        # pinned: the crossing eigenvalue meets the joint's neutral turning at 0, so the secant stops at
        # 1e-5 /tau, where the two are told apart (about 1e-5 in f)
        f, omega = onset(p, "both", 20.0, 30.0, tol=1e-5) if base == "pinned" else onset(p, "both", 30.0, 36.0)
        settled = fila_petsc.settle(p.with_(f=1.3 * f), dt_halvings=0)
        c = settled.classification
        height = float(np.mean([frame[2][2] for frame in settled.frames]))      # frames: (t, q, tip, ...)
        bases.append({"base": base, "stiffness": stiffness if base == "spring" else None, "onset": f, "frequency": omega,
                      "state_f": 1.3 * f, "label": c.label, "confidence": c.confidence,
                      "periods": list(c.periods), "tip_height": height})
        print(f"base {base} {stiffness:g}: onset {f:.4f}; at {1.3 * f:.3f}: {c.label} ({time.perf_counter() - t0:.0f} s)",
              flush=True)
    record = {"script": "studies/transition_zone/onsets.py", "N": N, "rows": rows, "bases": bases,
              "wall_s": time.perf_counter() - t0,
              "versions": {"fila_petsc": fila_petsc.__version__, "numpy": np.__version__},
              "units": {"length": "L (the zone: links within it of the base)", "in": "K_B/L^2 (nominal K_B)",
                        "off": "K_B/L^2", "frequency": "1/tau (Im lambda at the crossing)"}}
    (out / "onsets.json").write_text(json.dumps(record, indent=1))
    figure(rows, out / "onset.png")
    report(rows, record, out / "README.md")
    return bases


def figure(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.6), sharey=False)
    for k in STIFFNESS:
        r = [x for x in rows if x["k"] == k and x["b"] == 1.0]
        a.plot([x["length"] for x in r], [x["in"] for x in r], "o-", label=f"k = {k:g}")
    a.set_title("a stiffer or softer zone (both planes)", fontsize=9)
    for bb in ANISOTROPY:
        r = [x for x in rows if x["b"] == bb]
        b.plot([x["length"] for x in r], [x["off"] for x in r], "o-", label=f"off-plane, b = {bb:g}")
    r = [x for x in rows if x["b"] == ANISOTROPY[-1]]
    b.plot([x["length"] for x in r], [x["in"] for x in r], "k--", label="in-plane (every b)")
    b.set_title("an anisotropic zone", fontsize=9)
    for ax in (a, b):
        ax.axhline(UNIFORM, color="0.6", lw=0.8)
        ax.set_xlabel("zone length / L")
        ax.set_ylabel("critical force f* [K_B/L^2]")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def base_rows(bases):
    rows = ["| base | onset f* | Im λ at onset [1/τ] | state at 1.3 f* | periods [τ] | tip height [a] |",
            "|---|---|---|---|---|---|"]
    for b in bases:
        name = b["base"] if b["stiffness"] is None else f"spring, K_base = {b['stiffness']:g}"
        rows.append(f"| {name} | {b['onset']:.4f} | {b['frequency']:.3f} | {b['label']} ({b['confidence']:.2f}) | "
                    f"{', '.join(f'{x:.4f}' for x in b['periods']) or '–'} | {b['tip_height']:.2f} |")
    return rows


def base_summary(bases):
    clamped, pinned = bases[0], bases[-1]
    springs = [b for b in bases if b["base"] == "spring"]
    return (f"The softer the base, the lower the onset, from {clamped['onset']:.3f} (clamped) to {pinned['onset']:.3f} "
            f"(pinned), and the slower the oscillation that starts there: Im λ falls from {clamped['frequency']:.2f} "
            f"to {springs[-1]['frequency']:.2f} /τ at K_base = {springs[-1]['stiffness']:g}, and the pinned filament's "
            f"onset is a divergence (a real eigenvalue: Im λ = {pinned['frequency']:.0f}). Above onset every spring base "
            "whirls, as the clamped filament does in 3D (a rotating wave about the wall normal), ever slower and more "
            f"tilted (period {clamped['periods'][0]:.3f} to {springs[-1]['periods'][0]:.3f} τ, mean tip height "
            f"{clamped['tip_height']:.1f} to {springs[-1]['tip_height']:.1f} a); pinned, the filament leans over onto the "
            f"wall (tip height {pinned['tip_height']:.2f} a) and circles there, which the classifier calls "
            f"'{pinned['label']}'. The trend to hold this against, pinned follower-force filaments rotating where "
            "clamped ones beat (De Canio, Lauga & Goldstein 2017, filaments in free space), holds in the sense that "
            "the pinned filament rotates about its pivot; above a wall the clamped filament already rotates at onset "
            "(it whirls), and what the base changes is from a whirl about the upright to a rotation of the whole "
            "filament lying on the wall.")


def report(rows, record, path):
    iso = ["| zone length / L | " + " | ".join(f"k = {k:g}" for k in STIFFNESS) + " | 35.275 / (1 − ℓ)² |",
           "|---" * (len(STIFFNESS) + 2) + "|"]
    for length in LENGTHS:
        cells = [next((f"{x['in']:.4f}" for x in rows if x["k"] == k and x["b"] == 1.0 and x["length"] == length), "–")
                 for k in STIFFNESS]
        iso.append(f"| {length:g} | " + " | ".join(cells) + f" | {UNIFORM / (1 - length) ** 2 if length < 1 else float('inf'):.4f} |")
    ani = ["| zone length / L | " + " | ".join(f"b = {b:g}: in-plane, off-plane" for b in ANISOTROPY) + " |",
           "|---" * (len(ANISOTROPY) + 1) + "|"]
    for length in LENGTHS:
        ani.append(f"| {length:g} | " + " | ".join(f"{x['in']:.4f}, {x['off']:.4f}" for b in ANISOTROPY for x in rows
                                                  if x["b"] == b and x["length"] == length) + " |")
    whole = {x["b"]: x["off"] / UNIFORM for x in rows if x["length"] == 1.0 and x["b"] != 1.0}
    iso_of = {(x["k"], x["length"]): x["in"] for x in rows if x["b"] == 1.0}
    same = [abs(x["off"] - iso_of[(x["b"], x["length"])]) for x in rows if (x["b"], x["length"]) in iso_of
            and x["b"] != 1.0]
    text = f"""# A transition zone at the base: the onset of motion

Written by `studies/transition_zone/run.sh` (fila_petsc {record['versions']['fila_petsc']}, {record['wall_s']:.0f} s).
N = 20, ΔL = 2.2a, rpy-wall, κ0 = 0; f in units of the nominal K_B/L². A zone of the given length at the
base (the links within it, [docs/model.md](../../docs/model.md#profiles-along-the-filament-a-transition-zone))
has bending stiffness K_B k and anisotropy β = b (the rest of the filament K_B and β = 1). The onset is the
force at which the upright state's rightmost eigenvalue of each plane's bending crosses the imaginary axis
(its dense spectrum, the secant method to 1e-7 /τ).

A stiffer or softer zone keeps the filament isotropic: both planes cross together (a double Hopf point, as
for the uniform filament), at f*:

{chr(10).join(iso)}

At zone length 0 every column is the uniform filament's {rows[0]['in']:.4f} (35.275). A stiff zone shortens
the part that bends, a soft one lengthens it in effect. The rigid zone (k = 10⁶) is a clamp at the zone's
end: the last column is the onset of the shorter filament that is left, (1 − ℓ)L long, in the units of the
whole one's K_B/L², were it to move as a filament clamped at the wall (its base is lifted off the wall by the
zone instead, which its hydrodynamics feel: the difference between the two columns).

An anisotropic zone (b > 1) stiffens only the bending about ν (off-plane, in the (y, z) plane): the
in-plane onset stays the uniform filament's to the secant's tolerance, the off-plane one rises, so in-plane
beating goes first (in-plane, off-plane f*):

{chr(10).join(ani)}

With the zone over the whole filament (length 1) the off-plane onset is {', '.join(f'{v:.4f}' for v in whole.values())}
times 35.275 for b = {', '.join(f'{b:g}' for b in whole)}: the paper's β f* rule (that plane's stiffness
scaled, nothing else). And wherever both were computed (b = k = 2, 4) the off-plane onset of a zone of
anisotropy b is the onset of an isotropic zone of stiffness k = b (to {max(same):.1e}): in the plane it
stiffens, an anisotropic zone is a stiffer one, and the planes do not meet at the upright state.

![onsets](onset.png)

A compliant base (`-fil_base spring`): the joint above segment 1 (the anchoring stub, clamped) held by a
torsional spring of stiffness K_base [K_B/L] in series with its own bending, from the clamp (K_base → ∞)
to the pinned joint (`-fil_base pinned`). The onset of the upright state, and the state an IVP at 1.3
times it settles into (`fila_petsc.settle`, fila sweep's classifier; the tip's mean height over its last
window, L = 44 a):

{chr(10).join(base_rows(record["bases"]))}

{base_summary(record["bases"])}
"""
    path.write_text(text)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "results/transition_zone")
