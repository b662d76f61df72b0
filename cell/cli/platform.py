"""`cell platform ik|fk`: crank angles from a top pose and back, in mm and degrees."""

from __future__ import annotations

import argparse
import json

import numpy as np

from cell.cli import machine
from cell.config import finite_option
from cell.math import se3
from cell.robots import rss6


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("platform", help="6-RSS platform kinematics (ik, fk)")
    cmds = p.add_subparsers(dest="platform_command", required=True, metavar="ACTION")

    ik = cmds.add_parser("ik", help="crank angles [deg] for a top pose [mm, deg] in the platform base frame")
    ik.add_argument("--x-mm", type=float, default=0.0, help="top frame x in the base frame")
    ik.add_argument("--y-mm", type=float, default=0.0, help="top frame y in the base frame")
    assert rss6.REFERENCE.home_height is not None  # set by Geometry.__post_init__
    home_mm = rss6.REFERENCE.home_height * 1e3
    ik.add_argument(
        "--z-mm", type=float, default=None, help=f"top frame z (default: home; {home_mm:.3f} on the reference platform)"
    )
    ik.add_argument("--roll-deg", type=float, default=0.0, help="rotation about the base x axis")
    ik.add_argument("--pitch-deg", type=float, default=0.0, help="rotation about the base y axis")
    ik.add_argument("--yaw-deg", type=float, default=0.0, help="rotation about the base z (R = Rz Ry Rx)")
    ik.add_argument(
        "--paper-compensation",
        action="store_true",
        help="use the paper's compensation pose (4 deg about x, +13 mm y, +8 mm z from home; docs/spec.md §7)",
    )
    ik.add_argument("--json", action="store_true", help="print one JSON object")
    machine.add_option(ik)
    ik.set_defaults(func=_ik)

    fk = cmds.add_parser("fk", help="top pose [mm, deg] from six crank angles [deg]")
    fk.add_argument("--theta-deg", type=float, nargs=6, required=True, metavar="DEG", help="crank angles 1..6")
    fk.add_argument("--json", action="store_true", help="print one JSON object")
    machine.add_option(fk)
    fk.set_defaults(func=_fk)


def _pose_dict(T: np.ndarray) -> dict[str, float | None]:
    xyz, rpy = se3.to_xyz_rpy(T)
    x, y, z = (xyz * 1e3).tolist()
    roll, pitch, yaw = np.rad2deg(rpy).tolist()
    values = {"x_mm": x, "y_mm": y, "z_mm": z, "roll_deg": roll, "pitch_deg": pitch, "yaw_deg": yaw}
    return {k: v if np.isfinite(v) else None for k, v in values.items()}


def _pose_line(p: dict[str, float | None], digits: int) -> str:
    """One line of a `_pose_dict`: position [mm] and roll, pitch, yaw [deg] ("n/a" where not finite)."""

    def shown(v: float | None) -> str:
        return "n/a" if v is None else f"{v:.{digits}f}"

    xyz = "  ".join(f"{k} {shown(p[f'{k}_mm'])}" for k in "xyz")
    rpy = "  ".join(f"{k} {shown(p[f'{k}_deg'])}" for k in ("roll", "pitch", "yaw"))
    return f"pose  {xyz} mm   {rpy} deg"


def _degrees(values: np.ndarray) -> list[float | None]:
    return [None if not np.isfinite(v) else float(np.rad2deg(v)) for v in values]


def _ik(args: argparse.Namespace) -> int:
    g, _ = machine.machine(args)
    for name in ("x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg"):
        if getattr(args, name) is not None:  # the platform moves tens of mm and degrees; more is a typo
            finite_option("--" + name.replace("_", "-"), getattr(args, name), 1000.0 if name.endswith("mm") else 360.0)
    if args.paper_compensation:
        T = rss6.paper_compensation_pose(g)
    else:
        z = g.home_height if args.z_mm is None else args.z_mm * 1e-3
        xyz = np.array([args.x_mm * 1e-3, args.y_mm * 1e-3, z])
        T = se3.from_xyz_rpy(xyz, np.deg2rad([args.roll_deg, args.pitch_deg, args.yaw_deg]))
    sol = rss6.ik(T, g)
    out = {
        "pose": _pose_dict(T),
        "theta_deg": _degrees(sol.theta[0]),
        "theta_other_deg": _degrees(sol.theta_other[0]),
        "valid": sol.valid[0].tolist(),
        "reason": [rss6.IKReason(r).name for r in sol.reason[0]],
        "pose_valid": bool(sol.pose_valid[0]),
    }
    if args.json:
        print(json.dumps(out, indent=2, allow_nan=False))
    else:
        print(_pose_line(out["pose"], 3))
        for k in range(6):
            th = out["theta_deg"][k]
            shown = "   n/a  " if th is None else f"{th:8.3f}"
            print(f"crank {k + 1}  {shown} deg  {out['reason'][k]}")
    return 0 if out["pose_valid"] else 1


def _fk(args: argparse.Namespace) -> int:
    theta = np.deg2rad(np.asarray(finite_option("--theta-deg", args.theta_deg, 360.0)))
    g, _ = machine.machine(args)
    sol = rss6.fk(theta, geometry=g)
    status = rss6.FKStatus(int(sol.status[0]))
    pose = _pose_dict(sol.pose[0])
    out = {
        "theta_deg": list(args.theta_deg),
        "pose": pose,
        "residual_mm": float(sol.residual[0] * 1e3),
        "iterations": int(sol.iterations[0]),
        "status": status.name,
    }
    if args.json:
        print(json.dumps(out, indent=2, allow_nan=False))
    else:
        print(_pose_line(pose, 4))
        it, res = out["iterations"], out["residual_mm"]
        print(f"status {status.name} after {it} iterations, residual {res:.2e} mm")
    return 0 if status == rss6.FKStatus.CONVERGED else 1
