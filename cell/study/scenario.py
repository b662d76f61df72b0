"""Scenario files: TOML, units in the key names, parsed once into frozen dataclasses in SI.

Every key is documented in `scenarios/README.md`. An unknown key, a wrong type, a value out of range or a
missing mesh is a `ConfigError` naming the file, the key, the value and what is allowed.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from cell import mandrels
from cell.config import Table, load_toml
from cell.errors import ConfigError
from cell.layup import external, paths
from cell.layup.paths import ToolPath
from cell.mandrels import MeshMandrel
from cell.math import se3
from cell.planning.decompose import Mode, Settings
from cell.planning.program import ProgramSettings
from cell.robots import rss6
from cell.sim import perturb
from cell.sim.compaction import ForceSettings
from cell.sim.runner import SimSettings
from cell.sim.workcell import DEFAULT_ARM_BASE, Layout, arm_facing_platform
from cell.study import budget
from cell.study.budget import Budget, Estimate


@dataclass(frozen=True)
class Tolerances:
    """What a valid layup must meet (SI, angles in degrees as reported).

    Attributes:
        normal_error_deg: Largest roller normal error.
        tracking_error: Largest roller tracking error [m].
        contact_error: Largest contact distance error [m].
        chain_residual: Largest closed-chain residual [m].
        min_coverage: Smallest coverage of every ply inside its boundary (0..1).
        max_gap: Widest gap between laid tows [m].
        max_overlap: Widest overlap of laid tows [m].
    """

    normal_error_deg: float = 0.5
    tracking_error: float = 1e-4
    contact_error: float = 1e-4
    chain_residual: float = 1e-5
    min_coverage: float = 0.99
    max_gap: float = 0.76e-3
    max_overlap: float = 0.76e-3
    # --- compaction (cell.sim.compaction) ---
    compaction_force_pct: float = 20.0
    segment_force_ratio: float = 0.5
    min_clearance: float = 2e-3


#: Camera presets `cell.viz.render` draws: an overview of the cell, a close-up that follows the roller, the
#: view along the platform normal (looking down on the mandrel).
PRESETS = ("overview", "roller", "normal")


@dataclass(frozen=True)
class Output:
    """What `cell run` writes besides the log and summary."""

    video: bool = False
    width: int = 640
    height: int = 480
    fps: float = 30.0
    camera: str = "overview"
    speedup: float = 1.0  # video time = sim time / speedup


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario file."""

    file: Path
    name: str
    mandrel: mandrels.Mandrel
    layup: paths.Layup
    layout: Layout
    decomposition: Settings
    program: ProgramSettings
    simulation: SimSettings
    timestep: float
    tolerances: Tolerances
    output: Output = field(default_factory=Output)
    text: str = ""
    budget: Budget = field(default_factory=Budget)
    path_file: Path | None = None
    external: ToolPath | None = None
    external_speed: np.ndarray | None = None  # layup speed at each point of `external`, (M,) [m/s]
    perturb_bounds: perturb.Bounds = field(default_factory=perturb.Bounds)  # `cell run --perturb N`: [perturb]
    process: ForceSettings = field(default_factory=ForceSettings)

    def work(self) -> Estimate:
        """The estimated work of planning, checking and simulating this scenario (`cell.study.budget`)."""
        return budget.estimate(
            self.mandrel,
            self.layup,
            speed=self.program.speed,
            timestep=self.timestep,
            control_dt=self.program.control_dt,
            settle=self.simulation.settle,
        )


#: Files a results folder (`cell run`) or an export (`cell export`) writes beside the scenario copy: an
#: external path of one of these names would be overwritten by them.
RESERVED = (
    "path.csv",
    "path.npz",
    "log.npz",
    "summary.json",
    "scenario.toml",
    "manifest.json",
    "report.html",
    "program.json",
    "reference.csv",
    "events.csv",
    "arm.csv",
    "platform.csv",
    "stage.csv",
    "original_summary.json",
    "replay.json",
)

#: The default physics step on a mesh mandrel [ms] (1 ms elsewhere). A mesh collides as convex pieces, and
#: MuJoCo's convex solver now and then reads a pressed roller segment a few microns clear of one for a
#: step: the segment falls free for that step and strikes a quarter as deep at 0.5 ms as at 1 ms (0.15 mm
#: on the family's wave_r400 at 1 ms, which then failed its contact, force and tracking checks).
MESH_TIMESTEP_MS = 0.5
#: A scenario name names its default results folder, `results/<name>`: it may not steer it elsewhere.
NAME_RE = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,63}")


#: The `[platform]` keys of the 6-RSS geometry (docs/spec.md §3): the `rss6.Geometry` field each sets,
#: its default (the reference layout: r and L from the paper, the hexagons ours) and its bounds, in the
#: key's unit. Why each bound: scenarios/README.md, "[platform]".
PLATFORM_KEYS: dict[str, tuple[str, float, float, float]] = {
    "b_mm": ("b", 200.0, 60.0, 400.0),
    "d_mm": ("d", 40.0, 24.0, 100.0),
    "a_mm": ("a", 160.0, 40.0, 300.0),
    "c_mm": ("c", 40.0, 18.0, 100.0),
    "r_mm": ("r", 40.0, 21.0, 43.0),
    "L_mm": ("L", 160.0, 60.0, 300.0),
    "crank_limit_deg": ("crank_limits", 90.0, 10.0, 90.0),
    "rod_end_cone_deg": ("cone_bottom", 40.0, 5.0, 60.0),
    "top_cone_deg": ("cone_top", 40.0, 5.0, 60.0),
}


def platform_geometry(t: Table, settings: Settings) -> rss6.Geometry:
    """The platform geometry of a `[platform]` table, checked to be a machine that stands at its home.

    Args:
        t: The `[platform]` table.
        settings: The decomposition settings, whose singularity margins the home must meet.

    Raises:
        ConfigError: A key out of its bounds, a short side not shorter than its long side, or a geometry
            whose chains do not close at a level home inside every limit and clear of singularities.
    """
    values = {key: t.number(key, default, lo=lo, hi=hi) for key, (_, default, lo, hi) in PLATFORM_KEYS.items()}
    t.done()
    for short, long in (("d_mm", "b_mm"), ("c_mm", "a_mm")):
        if not values[short] < values[long]:
            raise ConfigError(
                t.file,
                t.key(short),
                values[short] * 1e3,
                f"less than {long} = {values[long] * 1e3:g} (the hexagon's short side; paper Eqs. 2 and 4)",
            )
    fields = {PLATFORM_KEYS[key][0]: value for key, value in values.items()}
    limit = fields.pop("crank_limits")
    shown = ", ".join(f"{key[:-3]} = {values[key] * 1e3:g}" for key in ("b_mm", "d_mm", "a_mm", "c_mm", "r_mm", "L_mm"))
    try:
        geometry = rss6.Geometry(crank_limits=(-limit, limit), **fields)
    except ConfigError as exc:
        raise ConfigError(t.file, t.section, shown + " mm", f"a platform whose chains close: {exc.allowed}") from None
    if (why := home_fault(geometry, settings)) is not None:
        raise ConfigError(t.file, t.section, shown + " mm", f"a platform that stands at its home: {why}")
    return geometry


_HOME_FAULTS = {
    rss6.IKReason.OUT_OF_REACH: "cannot reach its top joint",
    rss6.IKReason.CRANK_LIMIT: "is past its crank limit (crank_limit_deg)",
    rss6.IKReason.BALL_JOINT_CONE: "is past a ball joint's cone (rod_end_cone_deg, top_cone_deg)",
}


def home_fault(geometry: rss6.Geometry, settings: Settings) -> str | None:
    """Why the geometry's level home is not a working pose (a leg out of reach or past a limit, or a
    singularity closer than the decomposition accepts), or None."""
    home = np.asarray(geometry.home)[None]
    sol = rss6.ik(home, geometry)
    for k in np.flatnonzero(~sol.valid[0]):
        return f"leg {k + 1} {_HOME_FAULTS[rss6.IKReason(sol.reason[0, k])]} at home"
    a_hat, b_hat = rss6.normalised_jacobians(home, sol.theta, geometry)
    leg = int(np.argmin(np.abs(b_hat[0])))
    b_min = abs(b_hat[0, leg])
    if b_min < settings.min_b:
        return f"leg {leg + 1}'s rod is nearly in line with its crank at home (|B_ii| = {b_min:.3f} < {settings.min_b})"
    sv = np.linalg.svd(a_hat[0], compute_uv=False)
    if (inv_cond := sv[-1] / sv[0]) < settings.min_inv_cond_a:
        return (
            f"the platform is near a second-kind singularity at home "
            f"(1 / cond(A) = {inv_cond:.3g} < {settings.min_inv_cond_a:g})"
        )
    return None


def load(path: str | Path, mode: str | None = None, *, simulate: bool = True) -> Scenario:
    """Parse and validate a scenario file, and check its work against its budget (`cell.study.budget`).

    Args:
        path: The TOML file.
        mode: Override of `[decomposition] mode` (from the CLI).
        simulate: The scenario will be simulated: its simulated steps count against the budget too.

    Raises:
        ConfigError: A bad key or value, or work above the budget (naming the estimate and its key).
    """
    path = Path(path)
    data = load_toml(path)
    f = str(path)
    top = Table(data, f, "")
    name = top.string("name", path.stem)
    if not NAME_RE.fullmatch(name) or ".." in name:
        raise ConfigError(
            f,
            "name",
            name,
            "a plain folder name: letters, digits, '.', '_' or '-', at most 64, "
            "not starting with '.', no '/' or '..' (results go to results/<name>)",
        )
    top.string("description", "-")

    if not top.has("mandrel"):
        raise ConfigError(f, "mandrel", None, 'a [mandrel] table with kind = "plane", "bowl", "y_shape" or "mesh"')
    mandrel = mandrels.mandrel_from_table(top.sub("mandrel").data, f, path.parent)
    layup = paths.layup_from_table(top.sub("layup").data, f)

    t = top.sub("motion")
    program = ProgramSettings(
        speed=t.number("speed_mm_s", 50.0, lo=1.0, hi=1000.0),
        retract=t.number("retract_mm", 15.0, lo=0.0, hi=200.0),
        control_dt=t.number("control_period_ms", 5.0, lo=0.05, hi=50.0),
    )
    t.done()

    t = top.sub("layout")
    default = Layout()
    arm_xyz = t.numbers("arm_base_mm", tuple(1e3 * np.asarray(DEFAULT_ARM_BASE)), length=3, lo=-1000.0, hi=1000.0)
    plat_xyz = t.numbers(
        "platform_base_mm", tuple(1e3 * default.world_T_platform[:3, 3]), length=3, lo=-1000.0, hi=1000.0
    )
    if t.has("arm_yaw_deg"):
        world_T_arm = se3.from_xyz_rpy(arm_xyz, (0.0, 0.0, t.number("arm_yaw_deg", lo=-180.0, hi=180.0)))
    else:
        world_T_arm = arm_facing_platform(arm_xyz, plat_xyz[:2])
    layout = Layout(world_T_arm=world_T_arm, world_T_platform=se3.from_xyz_rpy(plat_xyz))
    t.done()

    t = top.sub("decomposition")
    mode_name = t.choice("mode", [m.value for m in Mode], "still")
    if mode is not None:
        if mode not in [m.value for m in Mode]:
            raise ConfigError(None, "--mode", mode, "one of " + ", ".join(m.value for m in Mode))
        mode_name = mode
    settings = Settings(
        mode=Mode(mode_name),
        min_wrist=t.number("min_wrist_deg", 3.0, lo=0.0, hi=60.0),
        platform_share=t.number("platform_share", 0.0, lo=0.0, hi=1.0),
        max_platform_shift=t.number("max_platform_shift_mm", 30.0, lo=0.0, hi=60.0),
        max_platform_tilt=t.number("max_platform_tilt_deg", 12.0, lo=0.0, hi=30.0),
    )
    t.done()
    settings = replace(settings, geometry=platform_geometry(top.sub("platform"), settings))

    t = top.sub("simulation")
    timestep = t.number("timestep_ms", MESH_TIMESTEP_MS if isinstance(mandrel, MeshMandrel) else 1.0, lo=0.05, hi=5.0)
    sim = SimSettings(
        settle=t.number("settle_s", 0.2, lo=0.0, hi=10.0),
        max_chain_residual=t.number("fault_chain_residual_mm", 0.1, lo=1e-4, hi=10.0),
    )
    t.done()
    if program.control_dt < timestep:
        raise ConfigError(
            f,
            "motion.control_period_ms",
            program.control_dt * 1e3,
            f">= simulation.timestep_ms = {timestep * 1e3:g} (the servos cannot follow targets faster than a step)",
        )

    t = top.sub("tolerances")
    tol = Tolerances(
        normal_error_deg=t.number("normal_error_deg", 0.5, lo=1e-3, hi=90.0) * 180.0 / np.pi,
        tracking_error=t.number("tracking_error_mm", 0.1, lo=1e-4, hi=100.0),
        contact_error=t.number("contact_error_mm", 0.1, lo=1e-4, hi=100.0),
        chain_residual=t.number("chain_residual_mm", 0.01, lo=1e-4, hi=10.0),
        min_coverage=t.number("min_coverage_pct", 99.0, lo=0.0, hi=100.0) / 100.0,
        max_gap=t.number("max_gap_mm", 0.76, lo=0.0, hi=100.0),
        max_overlap=t.number("max_overlap_mm", 0.76, lo=0.0, hi=100.0),
        compaction_force_pct=t.number("compaction_force_pct", 20.0, lo=0.0, hi=100.0, lo_open=True),
        segment_force_ratio=t.number("segment_force_ratio", 0.5, lo=0.0, hi=1.0),
        min_clearance=t.number("min_clearance_mm", 2.0, lo=0.0, hi=50.0),
    )
    t.done()

    # --- compaction (cell.sim.compaction) ---
    t = top.sub("process")
    process = ForceSettings(
        force=t.number("compaction_force_n", ForceSettings.force, lo=0.0, hi=1000.0),
        ramp=t.number("force_ramp_ms", 1e3 * ForceSettings.ramp, lo=10.0, hi=2000.0),
    )
    t.done()

    t = top.sub("output")
    out = Output(
        video=t.boolean("video", False),
        width=t.number("width_px", 640, lo=64, hi=1280, integer=True),
        height=t.number("height_px", 480, lo=48, hi=960, integer=True),
        fps=t.number("fps", 30.0, lo=1.0, hi=120.0),
        camera=t.choice("camera", PRESETS, "overview"),
        speedup=t.number("speedup", 1.0, lo=0.1, hi=100.0),
    )
    t.done()

    t = top.sub("path")
    path_file, ext, ext_speed = None, None, None
    tolerance = t.number("surface_tolerance_mm", 0.5, lo=0.001, hi=10.0)
    if t.has("file"):
        path_file = path.parent / t.string("file")
        if Path(t.string("file")).as_posix() in RESERVED:
            raise ConfigError(
                f,
                "path.file",
                t.string("file"),
                "a file name other than those of a results folder or an export: " + ", ".join(RESERVED),
            )
        read = external.read(path_file, mandrel, layup, tolerance)
        ext = read.path
        ext_speed = read.speed
        if ext_speed is not None:
            # The program's one layup speed (budget, export setpoint) is the file's slowest; the timing
            # takes the speed of each point (`pipeline.program_of`).
            program = replace(program, speed=float(ext_speed.min()))
    t.done()

    t = top.sub("perturb")
    bounds = perturb.Bounds(
        mass=t.number("mass_pct", 10.0, lo=0.0, hi=50.0) / 100.0,
        gain=t.number("gain_pct", 20.0, lo=0.0, hi=90.0) / 100.0,
        friction=t.number("friction_factor", 2.0, lo=1.0, hi=10.0),
        tool_offset=t.number("tool_offset_mm", 0.1, lo=0.0, hi=5.0),
        sampling=perturb.Sampling(t.choice("sampling", [m.value for m in perturb.Sampling], "uniform")),
    )
    t.done()

    t = top.sub("budget")
    default_limits = Budget()
    limits = Budget(
        **{
            k: t.number(k, getattr(default_limits, k), lo=1, hi=10**15, integer=True)
            for k in Budget.__dataclass_fields__
        }
    )
    t.done()
    top.done()
    sc = Scenario(
        file=path,
        name=name,
        mandrel=mandrel,
        layup=layup,
        layout=layout,
        decomposition=settings,
        program=program,
        simulation=sim,
        timestep=timestep,
        tolerances=tol,
        output=out,
        text=path.read_text(encoding="utf-8-sig"),
        budget=limits,
        path_file=path_file,
        external=ext,
        external_speed=ext_speed,
        perturb_bounds=bounds,
        process=process,
    )
    budget.check(sc.work(), limits, f, simulate=simulate)
    return sc
