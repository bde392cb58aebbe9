"""``g1-stack robustness SCENARIO --profile P --seeds A:B``: how far the robot may differ from the model before a
task fails. Each perturbation of ``sim.perturb`` alone at several magnitudes, then the profile as a whole, each a
``validate`` on the same seeds; writes ``robustness.json``, ``robustness.md`` (success and the task's error per
magnitude, and each perturbation's breaking point: the smallest magnitude whose success rate is below 90 %) and
``robustness.png``.

Profiles (the magnitudes a G1 is likely to differ by, and a harsher one):

- ``robot_like``: link masses +-10 % and foot friction 0.6, inside MuJoCo Playground's G1 randomisation (masses
  x U(0.9, 1.1), torso +U(-1, 1) kg, foot friction U(0.4, 1.0); mujoco_playground/_src/locomotion/g1/randomize.py);
  a 1 kg torso payload, inside unitree_rl_gym's G1 base mass range (-1, 3) kg (legged_gym/envs/g1/g1_config.py);
  armature +-5 % (Playground x U(1.0, 1.05)); the rest are this project's assumptions for a calibrated robot: 2 ms
  driver latency, 0.005 rad/s gyro bias, 0.01 rad IMU mounting tilt, 0.0005 rad encoder noise, a 1 degree floor,
  CoMs off by up to 5 mm, 0.3 N m of joint friction, torque constants and driver gains off by up to 5 %, the head
  camera off by up to 3 mm and 6 mrad.
- ``stress``: masses +-20 %, 3 kg payload, friction 0.4 (the low ends of both sources), 10 ms latency, 0.02 rad/s
  gyro bias, 0.03 rad tilt, 0.002 rad encoder noise, a 3 degree floor, CoMs off by up to 2 cm, 1 N m of joint
  friction, armature +-20 %, torque constants +-10 % and limits 20 % lower, gains +-15 %, the camera off by up to
  1 cm and 20 mrad.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import atomic
from .runner import validate

# each perturbation's sweep (magnitudes, from small to large) and how a magnitude is written as --set values
SWEEPS: dict[str, tuple[list, callable]] = {
    "link_mass_pct": ([5.0, 10.0, 20.0, 30.0], lambda m: [f"sim.perturb.link_mass_pct={m}"]),
    "torso_payload_kg": ([1.0, 3.0, 5.0, 8.0], lambda m: [f"sim.perturb.torso_payload_kg={m}"]),
    "foot_friction": ([0.8, 0.6, 0.4, 0.3], lambda m: [f"sim.perturb.foot_friction={m}"]),
    "floor_tilt_deg": ([1.0, 2.0, 3.0, 5.0], lambda m: [f"sim.perturb.floor_tilt_deg=[0.0, {m}]"]),
    "motor_latency_steps": ([1, 2, 5, 10], lambda m: [f"sim.perturb.motor_latency_steps={m}"]),
    "imu_gyro_bias_rad_s": ([0.005, 0.01, 0.02, 0.05], lambda m: [f"sim.perturb.imu_gyro_bias_rad_s=[{m}, {m}, {m}]"]),
    "imu_tilt_bias_rad": ([0.01, 0.02, 0.03, 0.05], lambda m: [f"sim.perturb.imu_tilt_bias_rad=[{m}, {m}]"]),
    "encoder_noise_rad": ([0.0005, 0.001, 0.002, 0.005], lambda m: [f"sim.perturb.encoder_noise_rad={m}"]),
    "link_com_offset_m": ([0.005, 0.01, 0.02, 0.04], lambda m: [f"sim.perturb.link_com_offset_m={m}"]),
    "joint_frictionloss_nm": ([0.3, 1.0, 2.0, 5.0], lambda m: [f"sim.perturb.joint_frictionloss_nm={m}"]),
    "armature_pct": ([5.0, 20.0, 50.0, 100.0], lambda m: [f"sim.perturb.armature_pct={m}"]),
    "torque_scale_pct": ([5.0, 10.0, 20.0, 40.0], lambda m: [f"sim.perturb.torque_scale_pct={m}"]),
    "torque_limit_derate_pct": ([10.0, 20.0, 40.0, 60.0], lambda m: [f"sim.perturb.torque_limit_derate_pct={m}"]),
    "gain_scale_pct": ([5.0, 15.0, 30.0, 50.0], lambda m: [f"sim.perturb.gain_scale_pct={m}"]),
    "camera_offset_m": ([0.003, 0.01, 0.02, 0.05], lambda m: [f"sim.perturb.camera_offset_m={m}",
                                                              f"sim.perturb.camera_tilt_rad={m * 2}"]),
}
PROFILES: dict[str, dict[str, float]] = {
    "robot_like": {"link_mass_pct": 10.0, "torso_payload_kg": 1.0, "foot_friction": 0.6, "floor_tilt_deg": 1.0,
                   "motor_latency_steps": 1, "imu_gyro_bias_rad_s": 0.005, "imu_tilt_bias_rad": 0.01,
                   "encoder_noise_rad": 0.0005, "link_com_offset_m": 0.005, "joint_frictionloss_nm": 0.3,
                   "armature_pct": 5.0, "torque_scale_pct": 5.0, "gain_scale_pct": 5.0, "camera_offset_m": 0.003},
    "stress": {"link_mass_pct": 20.0, "torso_payload_kg": 3.0, "foot_friction": 0.4, "floor_tilt_deg": 3.0,
               "motor_latency_steps": 5, "imu_gyro_bias_rad_s": 0.02, "imu_tilt_bias_rad": 0.03,
               "encoder_noise_rad": 0.002, "link_com_offset_m": 0.02, "joint_frictionloss_nm": 1.0,
               "armature_pct": 20.0, "torque_scale_pct": 10.0, "torque_limit_derate_pct": 20.0,
               "gain_scale_pct": 15.0, "camera_offset_m": 0.01},
}
NOMINAL_MAGNITUDE = {"foot_friction": 1.0}  # the model's value where it is not 0 (the plots start there)
ERROR_KEYS = ("hand_pos_error_m", "goal_error_m", "vel_tracking_rms")
BREAK_BELOW = 0.9


def profile_overrides(profile: str) -> list[str]:
    if profile not in PROFILES:
        raise ValueError(f"--profile {profile!r}: allowed {', '.join(PROFILES)}")
    return [s for k, m in PROFILES[profile].items() for s in SWEEPS[k][1](m)]


def _row(summary: dict) -> dict:
    key = next((k for k in ERROR_KEYS if k in summary), None)
    fell = summary.get("fell")
    return {"success_rate": summary["success_rate"], "n": summary["n"], "error_key": key,
            "error_mean": summary[key]["mean"] if key else None,
            "fall_rate": fell["mean"] if isinstance(fell, dict) else None}


def robustness(scenario: str, profile: str, seeds: list[int], out: Path, only: list[str] | None = None,
               jobs: int | None = None, overrides: list[str] | None = None, resume: bool = False,
               until_break: bool = False) -> dict:
    """Run the sweeps and the profile (``only``: these perturbations' sweeps; ``until_break``: each sweep ends at
    its breaking point); returns and writes the results."""
    bad = [k for k in (only or []) if k not in SWEEPS]
    if bad:
        raise ValueError(f"--only {bad[0]!r}: allowed {', '.join(SWEEPS)}")
    prof = profile_overrides(profile)
    out = Path(out)
    base = list(overrides or [])

    def run(tag: str, extra: list[str]) -> dict:
        return _row(validate(scenario, seeds, out / tag, base + extra, jobs, resume=resume, force=not resume))

    res: dict = {"scenario": scenario, "profile": profile, "profile_values": PROFILES[profile], "seeds": seeds,
                 "nominal": run("nominal", []), "perturbations": {}}
    for key in only or list(SWEEPS):
        mags, to_set = SWEEPS[key]
        rows = []
        for m in mags:
            rows.append({"magnitude": m, **run(f"{key}={m}", to_set(m))})
            if until_break and rows[-1]["success_rate"] < BREAK_BELOW:
                break
        broke = next((r["magnitude"] for r in rows if r["success_rate"] < BREAK_BELOW), None)
        res["perturbations"][key] = {"rows": rows, "breaking_point": broke}
    res["profile_result"] = run(f"profile_{profile}", prof)
    atomic.write_json(out / "robustness.json", res)
    atomic.write_text(out / "robustness.md", format_robustness(res))
    _plot(res, out / "robustness.png")
    return res


def format_robustness(res: dict) -> str:
    n = len(res["seeds"])
    width = max((len(SWEEPS[k][0]) for k in res["perturbations"]), default=0)
    lines = [f"# Robustness: {res['scenario']}, {n} seeds", "",
             f"nominal: success {res['nominal']['success_rate']:.2f}; profile {res['profile']}: success "
             f"{res['profile_result']['success_rate']:.2f}", "",
             "(each cell: magnitude: success rate, fall rate in brackets)", "",
             "| perturbation | " + " | ".join(f"magnitude {i + 1}" for i in range(width))
             + " | breaks below 90 % at |", "| --- " * (width + 2) + "|"]
    for key, p in res["perturbations"].items():
        cells = [f"{r['magnitude']:g}: {r['success_rate']:.2f}"
                 + (f" ({r['fall_rate']:.2f})" if r.get("fall_rate") is not None else "") for r in p["rows"]]
        cells += ["not run"] * (width - len(cells))  # past the breaking point (--until-break)
        broke = "not within the sweep" if p["breaking_point"] is None else f"{p['breaking_point']:g}"
        lines.append(f"| {key} | " + " | ".join(cells) + f" | {broke} |")
    return "\n".join(lines) + "\n"


def format_breaking_points(results: dict[str, dict]) -> str:
    """One Markdown table over several ``robustness`` results (column label -> result): per perturbation, the
    magnitude at which each task's success first drops below 90 %, "holds through M" where it never did."""
    keys = list(dict.fromkeys(k for r in results.values() for k in r["perturbations"]))
    lines = ["| perturbation | " + " | ".join(f"{label} ({len(r['seeds'])} seeds)" for label, r in results.items())
             + " |", "| --- " * (len(results) + 1) + "|"]
    for key in keys:
        cells = []
        for r in results.values():
            p = r["perturbations"].get(key)
            if p is None:
                cells.append("not run")
            elif p["breaking_point"] is not None:
                cells.append(f"{p['breaking_point']:g}")
            else:
                cells.append(f"holds through {p['rows'][-1]['magnitude']:g}")
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    lines.append("| nominal, success | " + " | ".join(f"{r['nominal']['success_rate']:.2f}" for r in results.values())
                 + " |")
    lines.append("| whole profile, success | " + " | ".join(
        f"{r['profile']}: {r['profile_result']['success_rate']:.2f}" for r in results.values()) + " |")
    return "\n".join(lines) + "\n"


def _plot(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(res["perturbations"])
    cols = min(4, max(1, len(keys)))
    rows = int(np.ceil(len(keys) / cols)) or 1
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 2.8 * rows), squeeze=False)
    for ax, key in zip(axes.ravel(), keys):
        r = res["perturbations"][key]["rows"]
        ax.plot([NOMINAL_MAGNITUDE.get(key, 0)] + [x["magnitude"] for x in r],
                [res["nominal"]["success_rate"]] + [x["success_rate"] for x in r], "o-")
        ax.axhline(BREAK_BELOW, color="r", ls="--", lw=0.8)
        ax.set(title=key, xlabel="magnitude", ylabel="success rate", ylim=(-0.05, 1.05))
    for ax in axes.ravel()[len(keys):]:
        ax.axis("off")
    fig.suptitle(f"{Path(res['scenario']).stem}: success against each perturbation "
                 f"({len(res['seeds'])} seeds; red: 90 %)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
