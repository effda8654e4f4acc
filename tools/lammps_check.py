#!/usr/bin/python3
"""A second code on tamp's packings: LAMMPS (`pair_style granular`, hertz/material normal,
mindlin/force tangential, no sliding, no contact damping) recomputes, on the prepared state of
a periodic tamp result,
  (a) the contact stress of the packing as it is (run 0), against tamp's summary stress and a
      recomputation here from the stored positions, and
  (b) the response to the probe's deformation of the cell (the linear probe's d_eps1..3,
      imposed affinely, the particles relaxed with damped dynamics), as G0 = d_sigma_zz /
      (2 gamma), at the probe's gamma and at 1/10 and 1/100 of it: the secant at gamma against
      tamp's dynamic probe (a secant at its gamma), the tangent extrapolated from the two small
      strains against tamp's linear probe (the tangent).
The law mapping (docs/verification.md): LAMMPS's E = 2 G (1 + nu) makes its hertz/material
and mindlin stiffnesses tamp's (PFC's) exactly, so nothing is scaled afterwards.

usage: /usr/bin/python3 tools/lammps_check.py RESULT.h5 [RESULT.h5 ...] [--lmp lmp] [--work DIR]
         [--stress-tol 1e-6] [--g0-tol 0.01] [--skip-probe]
Every RESULT must be a periodic run of the same prepared sample; the strain is taken from the
first linear-probe result (else the first one). Prints a table and, as the last line, a JSON
object. Exit status: 1 bad input or a LAMMPS failure (one line on stderr; LAMMPS's files are
kept and named), 2 command-line syntax, 3 a check beyond its tolerance.
"""
import argparse
import json
import math
import os
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib

import h5py
import numpy as np
from scipy.spatial import cKDTree

# What the checks read from a result's summary.
SUMMARY_KEYS = ("boundary", "stress_xx", "stress_yy", "stress_zz", "dt", "G0", "gamma", "d_eps1",
                "d_eps2", "d_eps3")


def fail(msg, status=1):
    print(f"lammps_check: {msg}", file=sys.stderr)
    sys.exit(status)


def material(cfg):
    m = cfg.get("material", {})
    return (float(m.get("density", 2650.0)), float(m.get("shear_modulus", 29.0e9)),
            float(m.get("poisson_ratio", 0.15)))


def read_result(path):
    """The prepared state, material and summary of one periodic result file."""
    if not os.path.isfile(path):
        fail(f"{path}: no such file")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        fail(f"{path}: not a readable HDF5 result ({e})")
    with f:
        if "results" not in f or "prepared" not in f or "particles" not in f:
            fail(f"{path}: no /results, /prepared or /particles group (not a tamp result with "
                 "its prepared state)")
        res = {k: (v.decode() if isinstance(v, bytes) else v)
               for k, v in f["results"].attrs.items()}
        missing = [k for k in SUMMARY_KEYS if k not in res]
        if missing:
            fail(f"{path}: /results lacks {', '.join(missing)}")
        if res.get("boundary") != "periodic":
            fail(f"{path}: boundary is '{res.get('boundary')}', not 'periodic' (LAMMPS gets "
                 "the periodic cell only)")
        prep = f["prepared"]
        try:
            x = np.stack([np.asarray(prep[k][...], dtype=float) for k in "xyz"], axis=1)
            r = np.asarray(f["particles"]["radius"][...], dtype=float)
            lo = np.asarray(prep.attrs["box_lo"], dtype=float)
            L = np.asarray(prep.attrs["box_length"], dtype=float)
        except KeyError as e:
            fail(f"{path}: missing {e} in /prepared or /particles")
        try:
            cfg = tomllib.loads(f.attrs["config"])
        except (KeyError, tomllib.TOMLDecodeError) as e:
            fail(f"{path}: cannot read the root attribute 'config' ({e})")
    if len(r) == 0 or len(r) != len(x) or L.shape != (3,) or np.any(L <= 0):
        fail(f"{path}: empty or inconsistent /prepared arrays or box")
    method = cfg.get("probe", {}).get("method", "dynamic")
    return {"path": path, "x": x, "r": r, "lo": lo, "L": L, "cfg": cfg, "res": res,
            "method": method}


def contacts(x, r, lo, L):
    """Overlapping pairs (i, j) by the minimum image, branch l = x_j - x_i and overlap."""
    u = np.mod(x - lo, L)
    u = np.where(u >= L, u - L, u)  # mod can round up to L itself
    tree = cKDTree(u, boxsize=L)
    pairs = tree.query_pairs(2.0 * r.max(), output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    l = x[j] - x[i]
    l -= L * np.round(l / L)
    d = np.linalg.norm(l, axis=1)
    overlap = r[i] + r[j] - d
    keep = overlap > 0.0
    return i[keep], j[keep], l[keep], d[keep], overlap[keep]


def hertz_stress(x, r, lo, L, G, nu):
    """Love-Weber stress (Pa, compression positive) of tamp's Hertz law at positions x, the
    mean normal force (N) and the contact count: sigma_ab = (1/V) sum fn n_a l_b."""
    i, j, l, d, overlap = contacts(x, r, lo, L)
    r_eff = r[i] * r[j] / (r[i] + r[j])
    fn = 4.0 / 3.0 * G / (1.0 - nu) * np.sqrt(r_eff * overlap) * overlap
    sigma = np.einsum("k,ka,kb->ab", fn / d, l, l) / np.prod(L)
    return sigma, float(fn.mean()), len(fn)


def write_data(path, x, r, lo, L, density):
    u = lo + np.mod(x - lo, L)  # LAMMPS wants every atom inside the box
    with open(path, "w") as g:
        g.write(f"tamp prepared state\n\n{len(r)} atoms\n1 atom types\n\n")
        for a, name in enumerate("xyz"):
            g.write(f"{lo[a]:.17g} {lo[a] + L[a]:.17g} {name}lo {name}hi\n")
        g.write("\nAtoms # sphere\n\n")
        for k in range(len(r)):
            g.write(f"{k + 1} 1 {2.0 * r[k]:.17g} {density:.17g} "
                    f"{u[k, 0]:.17g} {u[k, 1]:.17g} {u[k, 2]:.17g}\n")


def lammps_input(E, nu, dt, skin, strain, mean_force, chunk, max_chunks, damp_time, ub_target):
    """One LAMMPS run: the stress at step 0, then (max_chunks > 0) the cell strained by
    `strain` (extension positive, about the box centre) in one step with the particles given
    the affine velocities, so the tangential springs see the affine motion, then damped
    dynamics until the unbalanced ratio is below ub_target."""
    ex, ey, ez = strain
    s = f"""units si
atom_style sphere
boundary p p p
newton off
comm_modify vel yes
read_data packing.data
pair_style granular
# No contact damping (coefficient 0) and mu = 1e12: elastic Hertz-Mindlin without sliding.
pair_coeff * * hertz/material {E:.17g} 0.0 {nu:.17g} tangential mindlin/force NULL 0.0 1.0e12 damping velocity
neighbor {skin:.17g} bin
neigh_modify delay 0 every 1 check yes
timestep {dt:.17g}
compute p all pressure NULL virial
thermo_style custom step c_p[1] c_p[2] c_p[3] c_p[4] c_p[5] c_p[6]
thermo_modify format float %.17g
run 0 post no
print "TAMP_STRESS $(c_p[1]:%.17g) $(c_p[2]:%.17g) $(c_p[3]:%.17g) $(c_p[4]:%.17g) $(c_p[5]:%.17g) $(c_p[6]:%.17g)"
"""
    if max_chunks == 0:
        return s
    s += f"""fix integ all nve/sphere
# The pair forces before the drag below is added (fixes act in the order defined).
fix pairforce all store/force
# Mass-proportional drag on translation and rotation at zero temperature: the damping of the
# relaxation only, absent from the measured (pair) stress.
fix drag all langevin 0.0 0.0 {damp_time:.17g} 1 omega yes
variable fnet atom sqrt(f_pairforce[1]^2+f_pairforce[2]^2+f_pairforce[3]^2)
compute fnet_sum all reduce sum v_fnet
variable ub equal c_fnet_sum/(atoms*{mean_force:.17g})
variable cx equal 0.5*(xlo+xhi)
variable cy equal 0.5*(ylo+yhi)
variable cz equal 0.5*(zlo+zhi)
variable vx atom {ex:.17g}*(x-v_cx)/dt
variable vy atom {ey:.17g}*(y-v_cy)/dt
variable vz atom {ez:.17g}*(z-v_cz)/dt
velocity all set v_vx v_vy v_vz units box
fix strain all deform 1 x scale {1.0 + ex:.17g} y scale {1.0 + ey:.17g} z scale {1.0 + ez:.17g} remap v
thermo_style custom step v_ub c_p[1] c_p[2] c_p[3] c_p[4] c_p[5] c_p[6] lx ly lz
thermo_modify format float %.17g
run 1 post no
unfix strain
velocity all set 0.0 0.0 0.0 units box
print "TAMP_BOX $(lx:%.17g) $(ly:%.17g) $(lz:%.17g)"
thermo {chunk}
variable k loop {max_chunks}
label relax
run {chunk} post no
print "TAMP_CHECK $(step) $(v_ub:%.6e) $(c_p[1]:%.17g) $(c_p[2]:%.17g) $(c_p[3]:%.17g) $(c_p[4]:%.17g) $(c_p[5]:%.17g) $(c_p[6]:%.17g)"
if "$(v_ub) < {ub_target:.17g}" then "jump SELF relaxed"
next k
jump SELF relax
label relaxed
print "TAMP_RELAXED"
"""
    return s


def run_lammps(lmp, work, text):
    (work / "in.check").write_text(text)
    try:
        p = subprocess.run([lmp, "-in", "in.check", "-log", "log.lammps", "-screen", "none",
                            "-nocite"], cwd=work, capture_output=True, text=True)
    except OSError as e:
        fail(f"cannot run LAMMPS '{lmp}' ({e.strerror})")
    log = (work / "log.lammps").read_text() if (work / "log.lammps").exists() else ""
    if p.returncode != 0 or "ERROR" in log:
        err = next((ln for ln in log.splitlines() if "ERROR" in ln), None)
        err = err or (p.stderr.strip().splitlines() or ["no message"])[-1]
        fail(f"LAMMPS failed (exit {p.returncode}): {err.strip()} (input and log in {work})")
    return log


def stress_matrix(v):
    xx, yy, zz, xy, xz, yz = v
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", nargs="+")
    ap.add_argument("--lmp", default="lmp")
    ap.add_argument("--work", help="keep LAMMPS's files here (default: a temporary folder)")
    ap.add_argument("--stress-tol", type=float, default=1e-6)
    ap.add_argument("--g0-tol", type=float, default=0.01)
    ap.add_argument("--skip-probe", action="store_true", help="check the stress only")
    a = ap.parse_args(argv[1:])
    lmp = shutil.which(a.lmp)
    if lmp is None:
        fail(f"LAMMPS executable '{a.lmp}' not found (Debian: apt-get install lammps)")
    lmp = os.path.abspath(lmp)  # LAMMPS runs in the work folder

    runs = [read_result(p) for p in a.results]
    base = runs[0]
    for o in runs[1:]:
        if not (np.array_equal(o["x"], base["x"]) and np.array_equal(o["r"], base["r"])
                and np.array_equal(o["L"], base["L"])):
            fail(f"{o['path']}: its prepared state differs from {base['path']}'s")
    rho, G, nu = material(base["cfg"])
    E = 2.0 * G * (1.0 + nu)  # LAMMPS's E / (2 (1 - nu^2)) is then tamp's E* = G / (1 - nu)
    x, r, lo, L, res = base["x"], base["r"], base["lo"], base["L"], base["res"]
    sigma_py, mean_fn, n_contacts = hertz_stress(x, r, lo, L, G, nu)
    if n_contacts == 0:
        fail(f"{base['path']}: the prepared state has no contact")
    sigma_tamp = np.array([res[f"stress_{c}{c}"] for c in "xyz"], dtype=float)
    pressure = float(np.trace(sigma_py)) / 3.0

    work = pathlib.Path(a.work or tempfile.mkdtemp(prefix="lammps_check."))
    work.mkdir(parents=True, exist_ok=True)
    write_data(work / "packing.data", x, r, lo, L, rho)
    dt, skin = float(res["dt"]), 0.2 * r.min()  # tamp's probe time step; a small skin
    probe = next((o for o in runs if o["method"] == "linear"), base)
    pres = probe["res"]
    strain = np.array([-float(pres[k]) for k in ("d_eps2", "d_eps3", "d_eps1")])  # x y z, ext. +
    gamma = float(pres["gamma"])
    # Checks every elastic-wave transit of the longest edge; the drag relaxes in about two.
    solid = float(np.sum(4.0 / 3.0 * math.pi * r**3)) / float(np.prod(L))
    transit = float(L.max()) / math.sqrt(float(pres["G0"]) / (rho * solid))
    chunk = max(50, int(round(transit / dt)))
    ub_target = 1e-3 * float(base["cfg"].get("prepare", {}).get("unbalanced_ratio", 1e-5))

    def lammps(e, name, max_chunks):
        w = work / name
        w.mkdir(exist_ok=True)
        shutil.copy(work / "packing.data", w / "packing.data")
        log = run_lammps(lmp, w, lammps_input(E, nu, dt, skin, e, mean_fn, chunk, max_chunks,
                                                2.0 * transit, ub_target))
        m = re.search(r"^TAMP_STRESS (.*)$", log, re.M)
        checks = [[float(v) for v in ln.split()[1:]]
                  for ln in re.findall(r"^TAMP_CHECK .*$", log, re.M)]
        if m is None or (max_chunks and not checks):
            fail(f"LAMMPS printed no stress (log in {w})")
        if max_chunks and "TAMP_RELAXED" not in log:
            fail(f"LAMMPS did not relax to an unbalanced ratio of {ub_target:g} in "
                 f"{max_chunks * chunk} steps (log in {w})")
        box = re.search(r"^TAMP_BOX (.*)$", log, re.M)
        asked = L * (1.0 + np.asarray(e))
        if box and not np.allclose([float(v) for v in box.group(1).split()], asked, rtol=1e-12,
                                   atol=0.0):
            fail(f"LAMMPS's strained cell {box.group(1)} is not the cell asked for (log in {w})")
        last = checks[-1] if checks else None
        return (stress_matrix([float(v) for v in m.group(1).split()]),
                stress_matrix(last[2:8]) if last else None, int(last[0]) if last else 0)

    max_chunks = 0 if a.skip_probe else 5000
    sigma_lmp, sigma_ref, steps_ref = lammps([0.0, 0.0, 0.0], "reference", max_chunks)
    out = {"results": [o["path"] for o in runs], "n_particles": int(len(r)),
           "contacts": n_contacts, "E_lammps": E, "pressure": pressure,
           "stress_lammps": sigma_lmp.tolist(), "stress_recomputed": sigma_py.tolist(),
           "stress_tamp_diagonal": sigma_tamp.tolist(),
           "stress_lammps_vs_tamp":
               float(np.max(np.abs(np.diag(sigma_lmp) - sigma_tamp))) / pressure,
           "stress_lammps_vs_recomputed": float(np.max(np.abs(sigma_lmp - sigma_py))) / pressure}
    ok = max(out["stress_lammps_vs_tamp"], out["stress_lammps_vs_recomputed"]) <= a.stress_tol
    print(f"{len(r)} spheres, {n_contacts} contacts, p = {pressure:.6f} Pa; LAMMPS E = {E:.6g} Pa")
    print(f"(a) stress, max |difference| / p: LAMMPS vs tamp {out['stress_lammps_vs_tamp']:.2e}, "
          f"LAMMPS vs recomputed {out['stress_lammps_vs_recomputed']:.2e} "
          f"(tolerance {a.stress_tol:g})")
    if not a.skip_probe:
        # A secant modulus G(k gamma) at the probe's strain and at 1/10 and 1/100 of it. The
        # secant departs from the tangent linearly in the strain (Hertz: k ~ delta^(1/2)), so
        # (10 G(gamma / 100) - G(gamma / 10)) / 9 is the tangent to second order.
        secant = {}
        for k in (1.0, 0.1, 0.01):
            _, sigma, steps = lammps(k * strain, f"strained_{k:g}", max_chunks)
            d = sigma - sigma_ref
            secant[k] = {"G0": d[2, 2] / (2.0 * k * gamma), "steps": steps,
                         "lateral": [d[0, 0] / d[2, 2], d[1, 1] / d[2, 2]]}
        tangent = (10.0 * secant[0.01]["G0"] - secant[0.1]["G0"]) / 9.0
        out.update({"gamma": gamma, "unbalanced_target": ub_target, "steps_reference": steps_ref,
                    "G0_lammps": secant[1.0]["G0"], "G0_lammps_tangent": tangent,
                    "secant": [{"strain_factor": k, **v} for k, v in secant.items()]})
        print(f"(b) G0 from LAMMPS under the {probe['method']} probe's cell strain at gamma = "
              f"{gamma:g} x k, relaxed to an unbalanced ratio of {ub_target:g}:")
        for k, v in secant.items():
            print(f"    k = {k:<4g} G0 {v['G0']:.7g} Pa (lateral d_sigma / d_sigma_zz "
                  f"{v['lateral'][0]:+.1e}, {v['lateral'][1]:+.1e}; {v['steps']} steps)")
        print(f"    tangent (10 G(0.01) - G(0.1)) / 9: {tangent:.7g} Pa")
        # Like with like: the linear probe is the tangent, the dynamic probe a secant at gamma.
        out["tamp"] = []
        for o in runs:
            g = float(o["res"]["G0"])
            lmp_g = tangent if o["method"] == "linear" else secant[1.0]["G0"]
            rel = lmp_g / g - 1.0
            ok = ok and abs(rel) <= a.g0_tol
            out["tamp"].append({"path": o["path"], "method": o["method"], "G0": g,
                                "G0_lammps_vs_tamp": rel,
                                "G0_lammps_secant_vs_tamp": secant[1.0]["G0"] / g - 1.0,
                                "G0_lammps_tangent_vs_tamp": tangent / g - 1.0})
            what = "tangent" if o["method"] == "linear" else "secant at gamma"
            cross = out["tamp"][-1]["G0_lammps_secant_vs_tamp"]
            print(f"    tamp {o['method']} G0 {g:.7g} Pa: LAMMPS {what} {100 * rel:+.3f} % "
                  f"(tolerance {100 * a.g0_tol:g} %)"
                  + (f"; LAMMPS secant at gamma {100 * cross:+.3f} %"
                     if o["method"] == "linear" else ""))
    out["ok"] = bool(ok)
    print(json.dumps(out))
    if not a.work:
        shutil.rmtree(work, ignore_errors=True)
    if not ok:
        fail("a check is beyond its tolerance", 3)


if __name__ == "__main__":
    main(sys.argv)
