"""Control-period and physics-step study for tipcue.attitude (prints Markdown tables).

Part A, physics step: the flight software runs at Tc = 1 s; MuJoCo integrates with RK4 at
h = 1, 1/2, 1/4 s (and Euler / implicitfast at 1 s for context). Each run is compared with the same
closed loop integrated with RK4 at h = 1/32 s: largest attitude difference over the run, largest
wheel-speed difference, settle time; and the drift of the total angular momentum over one orbit
of random (bounded) wheel torques with wheels at up to 1500 rpm.

Part B, control period: Tc = 1, 1/2, 1/4, 1/10 s (RK4 with h = Tc), against a near-continuous
Tc = 1/20 s: P Tc / I_min, the spectral radius of the linearized discrete closed loop (steering +
rate servo + integral, ZOH plant with the wheels' gyroscopic coupling, at 0 and 21.7 N m s of
stored momentum: sqrt(3) x 1500 rpm), 60 deg slew settle times from 0 rpm and from
(+1000, -1000, +500) rpm, the largest body-rate component over omega_max, the residual error once
settled, nadir-tracking error over one orbit, and the CPU cost for 6 satellites.

Both parts run for one flight-software profile (``--profile``: ``paper``, the default, or
``bsk-rl-defaults``). Part B also tries Tc = 2 s with RK4 at h = 2 s (half the physics cost) and
says whether Tc divides the paper's scan phases (45 / 90 / 45 s) and broadcast period (50 s), which
the environment's clock needs.

Run: ``python bench/attitude_timing_study.py [--profile paper]`` (about a minute on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import math
import time

import mujoco
import numpy as np
from scipy.linalg import expm

from tipcue.attitude import (
    ATTITUDE_PROFILES,
    AttitudeSim,
    ControllerGains,
    build_model,
    mrp_subtract,
    principal_angle_rad,
    quat_to_dcm_NB,
    satellite_parameters,
    attitude_config,
    slew,
)
from tipcue.orbit import Ephemeris, ring

RPM = 2.0 * math.pi / 60.0
AXIS = np.ones(3) / math.sqrt(3.0)
SIGMA_60 = math.tan(math.radians(60.0) / 4.0) * AXIS
WHEELS_LOADED_RPM = (1000.0, -1000.0, 500.0)
SLEW_S = 600.0


def _angle_deg(sig_a, sig_b):
    return np.degrees(principal_angle_rad(mrp_subtract(sig_a, sig_b)))


def _slew(cfg, wheels_rpm, integrator=None):
    if integrator is None:
        return slew(SIGMA_60, wheels_rpm, SLEW_S, config=cfg)
    # study only: the same closed loop with another MuJoCo integrator
    sim = AttitudeSim(1, cfg)
    sim.model.opt.integrator = integrator
    sim.reset(np.zeros((1, 3)), np.zeros((1, 3)), np.asarray(wheels_rpm)[None] * RPM)
    sim.hold(0, SIGMA_60)
    traj = sim.advance_recorded(int(SLEW_S / cfg.control_period_s))
    rate_err = np.linalg.norm(traj.rate_error_B_rad_s[:, 0], axis=1)
    return traj.sigma_BN[:, 0], traj.wheel_speed_rad_s[:, 0], traj.t_s, _settle(traj.t_s, traj.attitude_error_norm[:, 0], rate_err, cfg)


def _settle(t, err, rate_err, cfg):
    hit = np.flatnonzero((err <= cfg.settle_tolerance_mrp) & (rate_err <= cfg.settle_rate_tolerance_rad_s))
    return float(t[hit[0]]) if hit.size else math.nan


def momentum_drift(h_s: float, n_orbit_s: int = 6000, seed: int = 0, u_max: float = 0.4) -> float:
    """Largest relative change of the total angular momentum (ECI) over one orbit of random wheel
    torques held for 1 s each (bounded cumulative impulse), wheels starting at U[-1500, 1500] rpm."""
    model = build_model(1, physics_step_s=h_s, wheel_max_torque_N_m=u_max)
    data = mujoco.MjData(model)
    p = satellite_parameters(model)
    rng = np.random.default_rng(seed)
    data.qvel[:3] = [1e-4, -1e-4, 5e-5]
    data.qvel[3:] = rng.uniform(-1500, 1500, 3) * RPM
    torques = np.diff(rng.uniform(-0.1, 0.1, (n_orbit_s + 1, 3)), axis=0)

    def h_eci():
        h_b = p.total_inertia_B_kg_m2 * data.qvel[:3] + p.wheel_spin_inertia_kg_m2 * data.qvel[3:]
        return quat_to_dcm_NB(data.qpos[:4]) @ h_b

    h0 = h_eci()
    nsub = int(round(1.0 / h_s))
    worst = 0.0
    for u in torques:
        data.ctrl[:] = u
        mujoco.mj_step(model, data, nstep=nsub)
        worst = max(worst, float(np.linalg.norm(h_eci() - h0) / np.linalg.norm(h0)))
    return worst


def nadir_run(cfg, duration_s, seed=3, n_sat=1, eph=None):
    if eph is None:
        r0, v0 = ring(n_sat).initial_state_eci()
        eph = Ephemeris.compute(r0, v0, duration_s + 10.0)
    sim = AttitudeSim(n_sat, cfg, ephemeris=eph)
    sim.reset_random(np.random.default_rng(seed))
    sim.point_nadir()
    traj = sim.advance_recorded(int(round(duration_s / cfg.control_period_s)))
    r, _ = eph.at_time_major(traj.t_s)
    nadir = -r / np.linalg.norm(r, axis=-1, keepdims=True)
    ang = np.degrees(np.arccos(np.clip(np.sum(nadir * traj.boresight_eci, axis=-1), -1, 1)))
    return traj, ang


def part_a(profile):
    rows = []
    ref_cfg = attitude_config(profile, physics_step_s=1.0 / 32.0)
    ref0 = slew(SIGMA_60, (0, 0, 0), SLEW_S, config=ref_cfg)
    ref1 = slew(SIGMA_60, WHEELS_LOADED_RPM, SLEW_S, config=ref_cfg)
    ref_nadir, _ = nadir_run(ref_cfg, 6000.0)
    cases = [("RK4", 1.0, None), ("RK4", 0.5, None), ("RK4", 0.25, None)]
    cases += [
        ("Euler", 1.0, mujoco.mjtIntegrator.mjINT_EULER),
        ("implicitfast", 1.0, mujoco.mjtIntegrator.mjINT_IMPLICITFAST),
    ]
    for name, h, integ in cases:
        cfg = attitude_config(profile, physics_step_s=h)
        row = {"integrator": name, "h_s": h}
        for key, ref, wheels in (("0rpm", ref0, (0, 0, 0)), ("loaded", ref1, WHEELS_LOADED_RPM)):
            if integ is None:
                res = slew(SIGMA_60, wheels, SLEW_S, config=cfg)
                sig, w, settle = res.sigma_BN, res.wheel_speed_rad_s, res.settle_time_s
            else:
                sig, w, _, settle = _slew(cfg, wheels, integ)
            row[f"att_diff_deg_{key}"] = float(np.max(_angle_deg(sig, ref.sigma_BN)))
            row[f"wheel_diff_rpm_{key}"] = float(np.max(np.abs(w - ref.wheel_speed_rad_s)) / RPM)
            row[f"settle_s_{key}"] = settle
        if integ is None:
            traj, _ = nadir_run(cfg, 6000.0)
            row["nadir_orbit_att_diff_deg"] = float(np.max(_angle_deg(traj.sigma_BN[:, 0], ref_nadir.sigma_BN[:, 0])))
            row["momentum_drift_rel"] = momentum_drift(h, u_max=cfg.wheel_max_torque_N_m)
        rows.append(row)
    return rows, {"settle_s_0rpm": ref0.settle_time_s, "settle_s_loaded": ref1.settle_time_s}


def closed_loop_matrix(tc, h_b, gains: ControllerGains, inertia_fsw, inertia_plant):
    """Linearized closed loop (sigma, omega, z) -> next sample, HOLD of a fixed attitude."""
    i_p_inv = np.diag(1.0 / np.asarray(inertia_plant))
    i_f = np.diag(inertia_fsw)
    hx = np.array([[0, -h_b[2], h_b[1]], [h_b[2], 0, -h_b[0]], [-h_b[1], h_b[0], 0]])
    a = np.zeros((6, 6))
    a[0:3, 3:6] = 0.25 * np.eye(3)
    a[3:6, 3:6] = i_p_inv @ hx  # linearized -omega x h
    b = np.zeros((6, 3))
    b[3:6] = i_p_inv
    aug = np.zeros((9, 9))
    aug[:6, :6] = a * tc
    aug[:6, 6:] = b * tc
    e = expm(aug)
    phi, gam = e[:6, :6], e[:6, 6:]
    k1, P, ki = gains.K1, gains.P, gains.Ki
    eye = np.eye(3)
    # z_k = z_{k-1} + Tc (omega + K1 sigma); torque on the bus = -L_r with
    # L_r = P (omega + K1 sigma) + Ki z_k - K1 [h x] sigma - I_fsw K1^2 / 4 sigma
    lr_sig = P * k1 * eye + ki * tc * k1 * eye - k1 * hx - i_f * k1**2 / 4.0
    lr_om = P * eye + ki * tc * eye
    lr_z = ki * eye
    m = np.zeros((9, 9))
    m[0:6, 0:3] = phi[:, 0:3] - gam @ lr_sig
    m[0:6, 3:6] = phi[:, 3:6] - gam @ lr_om
    m[0:6, 6:9] = -gam @ lr_z
    m[6:9, 0:3] = tc * k1 * eye
    m[6:9, 3:6] = tc * eye
    m[6:9, 6:9] = eye
    return m


def spectral_radius(tc, h_norm, gains, inertia_fsw, inertia_plant):
    worst = 0.0
    for d in (np.eye(3)[0], np.eye(3)[1], np.eye(3)[2], AXIS, np.array([1.0, -1.0, 0.0]) / math.sqrt(2)):
        m = closed_loop_matrix(tc, h_norm * d, gains, inertia_fsw, inertia_plant)
        worst = max(worst, float(np.max(np.abs(np.linalg.eigvals(m)))))
    return worst


def fast_rate_mode(tc, gains, inertia_fsw, inertia_plant):
    """The rate loop's eigenvalue (the one of smallest real part) about the body x axis (I_min),
    with its continuous-time counterpart exp(-P Tc / I_x)."""
    m = closed_loop_matrix(tc, np.zeros(3), gains, inertia_fsw, inertia_plant)
    idx = [0, 3, 6]  # sigma_x, omega_x, z_x decouple without wheel momentum
    lam = np.linalg.eigvals(m[np.ix_(idx, idx)])
    return complex(lam[np.argmin(lam.real)]), math.exp(-gains.P * tc / inertia_plant[0])


def throughput(cfg, n_sat=6, sim_s=600.0, reps=3):
    r0, v0 = ring(n_sat).initial_state_eci()
    eph = Ephemeris.compute(r0, v0, sim_s + 10.0)
    sim = AttitudeSim(n_sat, cfg, ephemeris=eph)
    n = int(round(sim_s / cfg.control_period_s))
    times = []
    for rep in range(reps):
        sim.reset_random(np.random.default_rng(rep))
        sim.point_nadir()
        t0 = time.process_time()
        sim.advance(n)
        times.append(time.process_time() - t0)
    return sim_s / float(np.median(times))


def divides_env_periods(tc: float) -> bool:
    """Whether Tc divides the paper's scan phases (45 / 90 / 45 s) and broadcast period (50 s)."""
    return all(abs(x / tc - round(x / tc)) < 1e-9 for x in (45.0, 90.0, 45.0, 50.0))


def part_b(profile):
    gains = attitude_config(profile).gains
    model = build_model(1)
    p = satellite_parameters(model)
    i_fsw = np.asarray(p.hub_inertia_B_kg_m2)
    i_plant = p.total_inertia_B_kg_m2
    h_loaded = math.sqrt(3.0) * 1500.0 * RPM * p.wheel_spin_inertia_kg_m2
    rows = []
    for tc, h in ((5.0, 1.0), (2.0, 2.0), (2.0, 1.0), (1.0, 1.0), (0.5, 0.5), (0.25, 0.25), (0.1, 0.1), (0.05, 0.05)):
        row = {
            "Tc_s": tc,
            "h_s": h,
            "env_ok": divides_env_periods(tc),
            "P_Tc_over_Imin": gains.P * tc / float(np.min(i_fsw)),
            "rho_h0": spectral_radius(tc, 0.0, gains, i_fsw, i_plant),
            "rho_h21.7": spectral_radius(tc, h_loaded, gains, i_fsw, i_plant),
        }
        lam, lam_c = fast_rate_mode(tc, gains, i_fsw, i_plant)
        row["rate_mode"] = lam.real if abs(lam.imag) < 1e-12 else f"{lam.real:.3g}{lam.imag:+.3g}j"
        row["rate_mode_continuous"] = lam_c
        if row["P_Tc_over_Imin"] >= 2.0:
            row["note"] = "rejected (P Tc / I_min >= 2)"
            rows.append(row)
            continue
        cfg = attitude_config(profile, control_period_s=tc, physics_step_s=h)
        for key, wheels in (("0rpm", (0, 0, 0)), ("loaded", WHEELS_LOADED_RPM)):
            res = slew(SIGMA_60, wheels, SLEW_S, config=cfg)
            row[f"settle_s_{key}"] = res.settle_time_s
            ref = slew(SIGMA_60, wheels, SLEW_S, config=attitude_config(profile, control_period_s=0.05,
                                                                          physics_step_s=0.05))
            t_common = res.t_s[res.t_s <= SLEW_S]
            idx_ref = np.rint(t_common / 0.05).astype(int)
            row[f"att_diff_vs_0.05_deg_{key}"] = float(np.max(_angle_deg(res.sigma_BN[: t_common.size],
                                                                          ref.sigma_BN[idx_ref])))
            row[f"max_rate_over_omega_max_{key}"] = float(np.max(np.abs(res.omega_BN_B)) / gains.omega_max_rad_s)
            after = res.t_s >= res.settle_time_s + 100.0
            row[f"residual_deg_{key}"] = float(np.max(res.error_deg[after])) if after.any() else math.nan
        _, ang = nadir_run(cfg, 6000.0)
        t = np.arange(ang.shape[0]) * tc
        row["nadir_err_deg_1000_6000s"] = float(np.max(ang[t >= 1000.0]))
        row["sim_s_per_cpu_s_S6"] = throughput(cfg)
        rows.append(row)
    return rows


def _fmt(x, digits=3):
    if isinstance(x, str):
        return x
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if abs(x) >= 1000:
        return f"{x:,.0f}"
    if x != 0 and (abs(x) < 1e-3):
        return f"{x:.1e}"
    return f"{x:.{digits}g}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="also print the raw rows as JSON lines")
    parser.add_argument("--profile", choices=tuple(ATTITUDE_PROFILES), default="paper", help="flight-software profile")
    args = parser.parse_args()
    t_start = time.time()
    rows_a, ref = part_a(args.profile)
    print(f"## Profile: {args.profile}\n")
    print("### Physics step (Tc = 1 s; reference: RK4 at h = 1/32 s)\n")
    print(
        "| integrator | h [s] | 60 deg slew, 0 rpm: max attitude diff [deg] | wheel diff [rpm] | settle [s] "
        "| 60 deg slew, (1000, -1000, 500) rpm: max attitude diff [deg] | wheel diff [rpm] | settle [s] "
        "| nadir, 1 orbit: max attitude diff [deg] | momentum drift over 1 orbit (relative) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows_a:
        print(
            f"| {r['integrator']} | {_fmt(r['h_s'])} | {_fmt(r['att_diff_deg_0rpm'])} | {_fmt(r['wheel_diff_rpm_0rpm'])} "
            f"| {_fmt(r['settle_s_0rpm'])} | {_fmt(r['att_diff_deg_loaded'])} | {_fmt(r['wheel_diff_rpm_loaded'])} "
            f"| {_fmt(r['settle_s_loaded'])} | {_fmt(r.get('nadir_orbit_att_diff_deg'))} "
            f"| {_fmt(r.get('momentum_drift_rel'))} |"
        )
    print(f"\nReference settle times: {ref['settle_s_0rpm']} s (0 rpm), {ref['settle_s_loaded']} s (loaded).\n")
    rows_b = part_b(args.profile)
    print("### Control period (RK4 at step h)\n")
    print(
        "| Tc [s] | h [s] | divides 45/90/45/50 s | P Tc / I_min | rate-mode eigenvalue, x axis (continuous: exp(-P Tc / I)) "
        "| spectral radius, h = 0 / 21.7 N m s "
        "| settle 60 deg, 0 rpm [s] | settle 60 deg, loaded [s] | max attitude diff vs Tc = 0.05 s (0 rpm, loaded) [deg] "
        "| max rate / omega_max (0 rpm, loaded) "
        "| residual after settle + 100 s [deg] (0 rpm, loaded) | nadir error, t in [1000, 6000] s [deg] "
        "| sim s per CPU s, S = 6 |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows_b:
        head = (f"| {_fmt(r['Tc_s'])} | {_fmt(r['h_s'])} | {'yes' if r['env_ok'] else 'no'} | {_fmt(r['P_Tc_over_Imin'])} "
                f"| {_fmt(r['rate_mode'])} ({_fmt(r['rate_mode_continuous'])}) | {_fmt(r['rho_h0'])} / {_fmt(r['rho_h21.7'])} ")
        if "note" in r:
            print(head + f"| {r['note']} | | | | | | |")
            continue
        print(
            head + f"| {_fmt(r['settle_s_0rpm'])} | {_fmt(r['settle_s_loaded'])} "
            f"| {_fmt(r['att_diff_vs_0.05_deg_0rpm'])}, {_fmt(r['att_diff_vs_0.05_deg_loaded'])} "
            f"| {_fmt(r['max_rate_over_omega_max_0rpm'])}, {_fmt(r['max_rate_over_omega_max_loaded'])} "
            f"| {_fmt(r['residual_deg_0rpm'])}, {_fmt(r['residual_deg_loaded'])} "
            f"| {_fmt(r['nadir_err_deg_1000_6000s'])} | {_fmt(r['sim_s_per_cpu_s_S6'])} |"
        )
    if args.json:
        for r in rows_a + rows_b:
            print(json.dumps(r))
    print(f"\n(study ran in {time.time() - t_start:.0f} s wall)")


if __name__ == "__main__":
    main()
