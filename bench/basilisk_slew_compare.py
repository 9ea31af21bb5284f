"""Cross-check tipcue's attitude slews against real Basilisk (the ``bsk`` wheel from PyPI).

Four cases: profiles "paper" and "bsk-rl-defaults", initial wheel speeds (+1000, -1000, +500) rpm
("loaded") and (0, 0, 0) ("zero"); from rest at sigma_BN = 0 to the fixed inertial attitude
sigma_RN = tan(60 deg / 4) (1, 1, 1) / sqrt(3). The Basilisk scenario is BSK-RL's attitude chain
without orbit forces: spacecraft hub (330 kg, diag(82.1, 98.4, 121.0) kg m^2), three HR16 wheels
(simIncludeRW, maxMomentum 50 N m s) on body x, y, z, simpleNav, inertial3D -> attTrackingError ->
mrpSteering -> rateServoFullNonlinear -> rwMotorTorque; dynamics process priority 200 and FSW
process priority 100, with BSK-RL's module priorities. Basilisk variants:

  bsk-1s      every task at 1 s (BSK-RL's sim_rate = fsw_rate = 1 s), as BSK-RL runs it: the hub
              (priority 2000) integrates [t_k, t_k+1] before the wheel effector (997) reads the
              command the FSW wrote at t_k, so that command acts over [t_k+1, t_k+2]
  bsk-1s-zoh  as bsk-1s, but the wheel effector runs before the hub integration, so the command
              computed at t_k is held over [t_k, t_k+1] (no extra step of delay)
  bsk-0.05s   dynamics and FSW at 0.05 s;  bsk-0.01s  at 0.01 s (the continuous-time reference)

Every run is sampled at 1 s. How to run both halves:

  /tmp/bskvenv/bin/python bench/basilisk_slew_compare.py --simulator basilisk --out /tmp/bsk_slews.json
  .venv/bin/python bench/basilisk_slew_compare.py --simulator tipcue --compare /tmp/bsk_slews.json

The second also runs tipcue at Tc = 0.05 s ("tipcue-0.05s") and prints one Markdown table per case:
settle time (|sigma_BR| <= 0.01, and |omega_BR| <= 0.01 rad/s in the paper profile), peak |omega_BN|,
the largest |omega_BR| over the last 100 s (a residual limit cycle), and the largest attitude
(principal angle of the relative attitude) and wheel-speed differences against tipcue (Tc = 1 s) and
against bsk-0.01s. Pass ``--servo-ki 0`` to both halves to turn the rate servo's integral off
(Basilisk's rateServoFullNonlinear integrates nothing on its first two calls, dt = 0 while its
priorTime is 0, where tipcue integrates from t = 0: with Ki = 0 that difference is gone).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

RPM = 2.0 * math.pi / 60.0
SIGMA_RN = (math.tan(math.radians(60.0) / 4.0) * np.ones(3) / math.sqrt(3.0)).tolist()
PROFILES = {  # omega_max [rad/s], servo P, u_max [N m], rate tolerance [rad/s]
    "paper": dict(omega_max=0.087, P=30.0, u_max=0.4, rate_tol=0.01),
    "bsk-rl-defaults": dict(omega_max=math.radians(3.0), P=150.0, u_max=0.2, rate_tol=math.inf),
}
WHEELS = {"loaded": (1000.0, -1000.0, 500.0), "zero": (0.0, 0.0, 0.0)}
CASES = [(p, w, 600.0 if (p, w) == ("bsk-rl-defaults", "loaded") else 300.0) for p in PROFILES for w in WHEELS]
BSK_VARIANTS = {  # name: (task period [s], wheel effector before the hub integration)
    "bsk-1s": (1.0, False), "bsk-1s-zoh": (1.0, True), "bsk-0.05s": (0.05, False), "bsk-0.01s": (0.01, False),
}
REFERENCE = "bsk-0.01s"
MASS_KG, INERTIA = 330.0, (82.1, 98.4, 121.0)
K1, K3, KI = 0.25, 3.0, 5.0


def basilisk_run(profile: str, wheels_rpm, duration_s: float, dt_s: float, zoh: bool, ki: float = KI) -> dict:
    from Basilisk.architecture import messaging
    from Basilisk.fswAlgorithms import attTrackingError, inertial3D, mrpSteering, rateServoFullNonlinear, rwMotorTorque
    from Basilisk.simulation import reactionWheelStateEffector, simpleNav, spacecraft
    from Basilisk.utilities import SimulationBaseClass, macros, simIncludeRW

    prof = PROFILES[profile]
    sim = SimulationBaseClass.SimBaseClass()
    sim.SetProgressBar(False)
    sim.CreateNewProcess("dyn", 200).addTask(sim.CreateNewTask("dynTask", macros.sec2nano(dt_s)))
    sim.CreateNewProcess("fsw", 100).addTask(sim.CreateNewTask("fswTask", macros.sec2nano(dt_s)))

    sc = spacecraft.Spacecraft()  # no gravity bodies: pure attitude
    sc.ModelTag = "sat"
    sc.hub.mHub = MASS_KG
    sc.hub.IHubPntBc_B = np.diag(INERTIA).tolist()
    sc.hub.sigma_BNInit = [[0.0], [0.0], [0.0]]
    sc.hub.omega_BN_BInit = [[0.0], [0.0], [0.0]]
    sim.AddModelToTask("dynTask", sc, ModelPriority=2000)

    factory = simIncludeRW.rwFactory()  # as BSK-RL's balancedHR16Triad + setup_reaction_wheel_dyn_effector
    for axis, omega in zip(np.eye(3).tolist(), wheels_rpm):
        factory.create("Honeywell_HR16", axis, maxMomentum=50.0, Omega=float(omega))
    for rw in factory.rwList.values():
        rw.u_max = prof["u_max"]
    rw_eff = reactionWheelStateEffector.ReactionWheelStateEffector()
    factory.addToSpacecraft("ReactionWheels", rw_eff, sc)
    sim.AddModelToTask("dynTask", rw_eff, ModelPriority=3000 if zoh else 997)

    nav = simpleNav.SimpleNav()
    nav.scStateInMsg.subscribeTo(sc.scStateOutMsg)
    sim.AddModelToTask("dynTask", nav, ModelPriority=1400)

    veh = messaging.VehicleConfigMsgPayload()
    veh.ISCPntB_B = np.diag(INERTIA).flatten().tolist()  # hub inertia, as BSK-RL's vcConfigMsg
    veh_msg = messaging.VehicleConfigMsg().write(veh)
    rw_cfg_msg = factory.getConfigMessage()

    ref = inertial3D.inertial3D()
    ref.sigma_R0N = SIGMA_RN
    err = attTrackingError.attTrackingError()
    err.attNavInMsg.subscribeTo(nav.attOutMsg)
    err.attRefInMsg.subscribeTo(ref.attRefOutMsg)
    steer = mrpSteering.mrpSteering()
    steer.guidInMsg.subscribeTo(err.attGuidOutMsg)
    steer.K1, steer.K3, steer.omega_max = K1, K3, prof["omega_max"]
    steer.ignoreOuterLoopFeedforward = False
    servo = rateServoFullNonlinear.rateServoFullNonlinear()
    servo.Ki, servo.P = ki, prof["P"]
    servo.integralLimit = 2.0 / ki * 0.1 if ki > 0 else 1.0  # BSK-RL's derivation
    servo.knownTorquePntB_B = [0.0, 0.0, 0.0]
    servo.guidInMsg.subscribeTo(err.attGuidOutMsg)
    servo.vehConfigInMsg.subscribeTo(veh_msg)
    servo.rwParamsInMsg.subscribeTo(rw_cfg_msg)
    servo.rwSpeedsInMsg.subscribeTo(rw_eff.rwSpeedOutMsg)
    servo.rateSteeringInMsg.subscribeTo(steer.rateCmdOutMsg)
    motor = rwMotorTorque.rwMotorTorque()
    motor.rwParamsInMsg.subscribeTo(rw_cfg_msg)
    motor.vehControlInMsg.subscribeTo(servo.cmdTorqueOutMsg)
    motor.controlAxes_B = np.eye(3).flatten().tolist()
    rw_eff.rwMotorCmdInMsg.subscribeTo(motor.rwMotorTorqueOutMsg)
    for module, priority in ((ref, 1198), (err, 1197), (steer, 1196), (servo, 1195), (motor, 1194)):
        sim.AddModelToTask("fswTask", module, ModelPriority=priority)

    one_s = macros.sec2nano(1.0)
    recs = [sc.scStateOutMsg.recorder(one_s), rw_eff.rwSpeedOutMsg.recorder(one_s), err.attGuidOutMsg.recorder(one_s)]
    for rec in recs:
        sim.AddModelToTask("fswTask", rec, ModelPriority=1)
    sim.InitializeSimulation()
    sim.ConfigureStopTime(macros.sec2nano(duration_s))
    sim.ExecuteSimulation()
    st, ws, guid = recs
    return dict(
        t_s=(np.asarray(st.times()) * 1e-9).tolist(),
        sigma_BN=np.asarray(st.sigma_BN).tolist(),
        omega_BN_B=np.asarray(st.omega_BN_B).tolist(),
        wheel_rpm=(np.asarray(ws.wheelSpeeds)[:, :3] / RPM).tolist(),
        sigma_BR_norm=np.linalg.norm(np.asarray(guid.sigma_BR), axis=1).tolist(),
        omega_BR_norm=np.linalg.norm(np.asarray(guid.omega_BR_B), axis=1).tolist(),
    )


def tipcue_run(profile: str, wheels_rpm, duration_s: float, tc_s: float, ki: float = KI) -> dict:
    from tipcue.attitude import attitude_config, slew

    cfg = attitude_config(profile, control_period_s=tc_s, physics_step_s=tc_s, servo_Ki=ki)
    res = slew(np.asarray(SIGMA_RN), wheels_rpm, duration_s, config=cfg)
    every = int(round(1.0 / tc_s))  # sample at 1 s
    pick = lambda a: np.asarray(a)[::every].tolist()  # noqa: E731
    return dict(
        t_s=pick(res.t_s), sigma_BN=pick(res.sigma_BN), omega_BN_B=pick(res.omega_BN_B),
        wheel_rpm=pick(np.asarray(res.wheel_speed_rad_s) / RPM), sigma_BR_norm=pick(res.error_norm_mrp),
        omega_BR_norm=pick(res.rate_error_norm_rad_s),
    )


def mrp_to_quat(s):
    s = np.asarray(s, dtype=float)
    s2 = np.sum(s * s, axis=-1, keepdims=True)
    return np.concatenate([(1.0 - s2) / (1.0 + s2), 2.0 * s / (1.0 + s2)], axis=-1)


def angle_between_deg(sig_a, sig_b):
    """Principal angle of the relative attitude of two MRP histories [K, 3] (deg)."""
    qa, qb = mrp_to_quat(sig_a), mrp_to_quat(sig_b)
    w = np.sum(qa * qb, axis=-1)  # scalar part of conj(qa) * qb
    v = qa[:, :1] * qb[:, 1:] - qb[:, :1] * qa[:, 1:] - np.cross(qa[:, 1:], qb[:, 1:])
    return np.degrees(2.0 * np.arctan2(np.linalg.norm(v, axis=-1), np.abs(w)))


def settle_time(run: dict, profile: str) -> float:
    rate_tol = PROFILES[profile]["rate_tol"]
    ok = (np.asarray(run["sigma_BR_norm"]) <= 0.01) & (np.asarray(run["omega_BR_norm"]) <= rate_tol)
    hit = np.flatnonzero(ok)
    return float(np.asarray(run["t_s"])[hit[0]]) if hit.size else math.nan


def differences(a: dict, b: dict):
    n = min(len(a["t_s"]), len(b["t_s"]))
    if not np.allclose(np.asarray(a["t_s"])[:n], np.asarray(b["t_s"])[:n]):
        raise RuntimeError("sample times differ between runs")
    att = angle_between_deg(np.asarray(a["sigma_BN"])[:n], np.asarray(b["sigma_BN"])[:n]).max()
    wheel = np.abs(np.asarray(a["wheel_rpm"])[:n] - np.asarray(b["wheel_rpm"])[:n]).max()
    return float(att), float(wheel)


def case_key(profile, wheels, duration):
    return f"{profile}/{wheels}/{duration:.0f}s"


def print_tables(runs: dict) -> None:
    fmt = lambda x: "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g}"  # noqa: E731
    base = "tipcue" if "tipcue" in runs else None
    for profile, wheels, duration in CASES:
        key = case_key(profile, wheels, duration)
        print(f"\n### {key} (wheels {WHEELS[wheels]} rpm)\n")
        heads = ["run", "settle [s]", "peak |w| [deg/s]", "last-100s max |w_BR| [rad/s]"]
        if base:
            heads += ["max d_att vs tipcue [deg]", "max d_wheel vs tipcue [rpm]"]
        heads += [f"max d_att vs {REFERENCE} [deg]", f"max d_wheel vs {REFERENCE} [rpm]"]
        print("| " + " | ".join(heads) + " |\n|" + "---|" * len(heads))
        for name, by_case in runs.items():
            run = by_case[key]
            peak = np.degrees(np.linalg.norm(np.asarray(run["omega_BN_B"]), axis=1).max())
            tail = float(np.max(np.asarray(run["omega_BR_norm"])[-100:]))
            cells = [name, fmt(settle_time(run, profile)), fmt(float(peak)), f"{tail:.2g}"]
            for other in ([base] if base else []) + [REFERENCE]:
                cells += [fmt(d) for d in differences(run, runs[other][key])] if other in runs else ["n/a", "n/a"]
            print("| " + " | ".join(cells) + " |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--simulator", choices=("basilisk", "tipcue"), required=True)
    ap.add_argument("--out", help="write this simulator's trajectories to this JSON file")
    ap.add_argument("--compare", help="JSON file of the other simulator's trajectories to compare with")
    ap.add_argument("--servo-ki", type=float, default=KI, help="rate-servo Ki (0: no integral; default 5)")
    args = ap.parse_args()
    runs: dict = {}
    if args.simulator == "basilisk":
        for name, (dt, zoh) in BSK_VARIANTS.items():
            t0 = time.perf_counter()
            runs[name] = {case_key(p, w, d): basilisk_run(p, WHEELS[w], d, dt, zoh, args.servo_ki) for p, w, d in CASES}
            print(f"{name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    else:
        for name, tc in (("tipcue", 1.0), ("tipcue-0.05s", 0.05)):
            runs[name] = {case_key(p, w, d): tipcue_run(p, WHEELS[w], d, tc, args.servo_ki) for p, w, d in CASES}
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"simulator": args.simulator, "servo_Ki": args.servo_ki, "sigma_RN": SIGMA_RN, "runs": runs}, f)
    if args.compare:
        with open(args.compare) as f:
            data = json.load(f)
        if data.get("servo_Ki") != args.servo_ki:
            raise SystemExit(f"{args.compare} was made with --servo-ki {data.get('servo_Ki')}, not {args.servo_ki}")
        other = data["runs"]
        runs = {**runs, **other} if args.simulator == "tipcue" else {**other, **runs}
    print_tables(runs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
