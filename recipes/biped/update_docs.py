"""Regenerates the generated sections of docs/biped.md: the tables of the two models' parameters
and the learner's options, from the code and its calibrations (docs/biped_calibration.json,
gaitctl/systems/biped/calibration3d.json), and the report of the reproduction's runs on the 3-D model (results/biped/report/biped.md, written by recipes/biped/reproduce.sh's
`gaitctl report`) and of the same recipes on the frontal-plane model
(results/biped/frontal/report/biped.md), each with when and where it was computed, and the
reproduction's witnesses (recipes/biped/witness.json and witness_frontal.json,
gaitctl/apps/witness.py). reproduce.sh runs it last.

    python recipes/biped/update_docs.py                 # from the repository root
    python recipes/biped/update_docs.py --parameters    # the parameter tables alone
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import re
import sys
from datetime import date
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.apps import witness  # noqa: E402
from gaitctl.report.docsections import load_average, machine, replace_section  # noqa: E402
from gaitctl.report.render import markdown_table  # noqa: E402
from gaitctl.systems.biped import body3d  # noqa: E402
from gaitctl.systems.biped.actor_critic import ActorCriticConfig  # noqa: E402
from gaitctl.systems.biped.analysis import AIRTIME_SHARE, WALKING_LIFT_MM, passive_swing_s  # noqa: E402
from gaitctl.systems.biped.model import Body  # noqa: E402
from gaitctl.systems.biped.robot import BipedConfig  # noqa: E402
from gaitctl.systems.biped.walker import CONTROL_PERIOD, Walker  # noqa: E402

SCRIPT = "recipes/biped/update_docs.py"
RECIPES = ("flat", "feedback", "passive")
#: each generated section: the folder of its runs, its witness, and the runs
#: tests/test_reproduction_witness.py begins again (their first trials): seed 1 of the learner
#: from w = 0, of the hand-designed law and of w = 0, as reproduce.sh makes them
SECTIONS = {
    "reproduction": ("results/biped", "witness.json",
                     {f"results/biped/{name}/seed-1": {"recipe": f"recipes/biped/{name}.yaml", "seed": 1}
                      for name in RECIPES}),
    "frontal": ("results/biped/frontal", "witness_frontal.json",
                {f"results/biped/frontal/{name}/seed-1": {"recipe": f"recipes/biped/{name}.yaml", "seed": 1,
                                                          "set": {"robot.model": "frontal"}}
                 for name in RECIPES}),
}


#: the frontal model's Body: (field, parameter, value shown, source); the calibrated fields' source
#: is the calibration's
FRONTAL = (("mass", "mass m", "{:g} kg", "the paper"),
           ("height", "standing height", "{:g} m", "the paper"),
           ("com_height", "centre of mass height h", "{:g} m", "assumed: half the height"),
           ("gyration", "radius of gyration k", "{:g} m", "assumed: a uniform 0.44 x 0.2 m slab"),
           ("foot_radius", "foot radius R", "{:.2f} m",
            "assumed (the paper says only \"large curved feet\"): ~0.7 of the height"),
           ("ankle_height", "ankle height a", "{:g} m", "assumed"),
           ("half_spacing", "contact half spacing d", "{:.5f} m", ""),
           ("rolling_damping", "rolling resistance c", "{:.4f} N m s/rad", ""),
           ("sagittal_coupling", "sagittal coupling kappa", "{:.4f}", ""),
           ("step_length", "step length L_s", lambda v: f"{100 * v:g} cm", "the paper"))
#: the 3-D model's Body3D: (fields, parameter, value shown from the calibrated body, source); the
#: calibrated fields' source is calibration3d.json's
BODY3D = ((("mass",), "mass", lambda b: f"{b.mass:g} kg", "the paper"),
          (("height",), "standing height", lambda b: f"{b.height:g} m", "the paper"),
          (("servo_torque",), "ankle servo stall torque", lambda b: f"{b.servo_torque:g} N m",
           "Dynamixel AX-12A e-Manual, at 12 V"),
          (("servo_speed",), "ankle servo no-load speed",
           lambda b: f"{b.servo_speed * 60 / (2 * math.pi):.3g} rpm ({b.servo_speed:.2f} rad/s)",
           "Dynamixel AX-12A e-Manual, at 12 V"),
          (("servo_stiffness",), "ankle servo stiffness", lambda b: f"{b.servo_stiffness:g} N m/rad",
           "full torque over a compliance slope of 8 units (2.34 deg; the AX-12A's default 32, 9.1 N m/rad, lets "
           "the stance ankle sag ~0.1 rad under the body)"),
          (("servo_mass",), "servo mass", lambda b: f"{1000 * b.servo_mass:g} g each, two a foot (roll and pitch)",
           "Dynamixel AX-12A e-Manual"),
          (("sole_mass",), "sole plate mass", lambda b: f"{b.sole_mass:g} kg", "assumed"),
          (("mu",), "friction mu", lambda b: f"{b.mu:g}", "assumed: a rubber sole on a hard floor"),
          (("torsion",), "torsional friction", lambda b: f"{b.torsion:g} m (torque up to {b.torsion:g} m x N)",
           "assumed: a ~1.5 cm contact patch"),
          (("contact_time",), "contact time constant (`contact_time`)", lambda b: f"{1000 * b.contact_time:g} ms",
           "assumed: MuJoCo's solref, critically damped (Contact under the controllers varies it)"),
          (("foot_spacing",), "ankle axes apart (`foot_spacing`)", lambda b: f"{100 * b.foot_spacing:g} cm", "assumed"),
          (("foot_width", "foot_length"), "sole width (`foot_width`), length",
           lambda b: f"{100 * b.foot_width:g} cm, {100 * b.foot_length:g} cm",
           "assumed: the inner edges {gap} cm apart"),
          (("ankle_height",), "ankle height", lambda b: f"{100 * b.ankle_height:g} cm", "assumed (as the frontal model)"),
          (("hip_height",), "hip axis height", lambda b: f"{b.hip_height:g} m", "assumed"),
          (("gyration",), "each leg's gyration about its centre of mass",
           lambda b: f"({', '.join(f'{g:g}' for g in b.gyration)}) m x (s, s, 1) in roll, pitch, yaw",
           "a uniform 0.40 x 0.10 x 0.06 m frame, s calibrated"),
          (("foot_radius",), "sole radius across, R", lambda b: f"{b.foot_radius:.3f} m", ""),
          (("sagittal_radius",), "sole radius along, R_s", lambda b: f"{b.sagittal_radius:.3f} m", ""),
          (("com_height",), "legs' centre of mass height", lambda b: f"{b.com_height:.3f} m", ""),
          (("hip_damping",), "hip damping", lambda b: f"{b.hip_damping:.3f} N m s/rad", ""),
          (("gyration_scale",), "gyration scale s", lambda b: f"{b.gyration_scale:.3f}", ""))
#: Body3D's fields no row shows, and why
BODY3D_NOT_SHOWN = {"rolling_damping": "the floor's, set from the terrain's `rolling_damping`"}
#: the frontal calibration's targets: what the paper says of each, and the unit
TARGETS = {"step_period_s": ("the feet make the robot walk at 0.8 Hz: one return-map step at the desired gait", "s"),
           "fixed_point_0.03_rad_s": ("the desired gait (1.0 rad/s at the crossing) is the passive walker's down "
                                      "0.03 rad", "rad/s"),
           "eigenvalue_0.027": ("passive walking down 0.027 rad: largest return-map eigenvalue", "")}
#: the learner's options: (unit, source)
OPTIONS = {"gamma": ("", "the paper: best with 0 <= gamma <= 0.2; below 1, since v(0) = g/(1 - gamma) (the "
                         "derivation allows 1)"),
           "sigma": ("rad", "the paper gives none: chosen by the learner's own objective on other seeds (below)"),
           "eta_w": ("", "likewise"),
           "eta_v": ("", "the paper gives none; not varied"),
           "command_limit": ("rad", "the servos' range, which the walker clips each command to; each w_i is kept "
                                    "within it after its update (a weight beyond it commands nothing more, so the "
                                    "noise on it changes no outcome and its updates would only random-walk it away)"),
           "policy_roll": ("", "the paper's 5 tiles; the range chosen to cover the walker's roll short of a fall"),
           "policy_roll_velocity": ("", "the paper's 7 tiles; the range chosen to cover every roll velocity short "
                                        "of a fall"),
           "value_roll_velocity": ("", "the paper's 11 tiles; the range chosen to cover the crossing velocities"),
           "learn": ("", "false: the policy frozen (`recipes/biped/evaluate.yaml`)"),
           "start_from": ("", "`{run, recipe}`: w and v replayed from a run's log; its tilings must be this "
                              "recipe's. Without `recipe` the run must be there (else a recipe error at "
                              "`start_from.run`); with it, `run` makes the run first when it is not complete, and "
                              "`validate` says so")}


def _table(header: str, rows: list[tuple]) -> str:
    return "\n".join(markdown_table(header.strip("| ").split(" | "), rows))


def frontal_parameters(root: Path = ROOT) -> str:
    """The frontal model's Body as the walker builds it, the calibrated fields marked so."""
    body, fitted = Body(), json.loads((root / "docs" / "biped_calibration.json").read_text())["fitted"]
    rows = [(label, shown(getattr(body, name)) if callable(shown) else shown.format(getattr(body, name)),
             "calibrated" if name in fitted else source)
            for name, label, shown, source in FRONTAL]
    swing = passive_swing_s(Walker(body))
    target = BipedConfig.model_fields["target_roll_velocity"].default
    rows += [("control rate", f"{1 / CONTROL_PERIOD:g} Hz", "the paper"),
             ("desired state x_d", f"theta_roll = 0, d theta_roll/dt = {target:.1f} rad/s", "the paper"),
             ("a walking step", f"crossed, airtime >= {AIRTIME_SHARE:g} of the passive swing ({swing:.3f} s), a step "
                                f"forward, {WALKING_LIFT_MM:g} mm clearance", "assumed (The walking step, below)")]
    return _table("| parameter | value | source |", rows)


def frontal_calibration(root: Path = ROOT) -> str:
    """docs/biped_calibration.json's targets, the model's values and the residuals."""
    fit = json.loads((root / "docs" / "biped_calibration.json").read_text())
    rows = []
    for name, (what, unit) in TARGETS.items():
        unit = f" {unit}" if unit else ""
        residual = round(100 * fit["relative_residuals"][name], 2) + 0.0  # + 0.0: no "-0.00"
        rows.append((what, f"{fit['targets'][name]:g}{unit}", f"{fit['model'][name]:.4f}{unit}", f"{residual:.2f} %"))
    return _table("| the paper | target | the simulator | residual |", rows)


def body3d_parameters(root: Path = ROOT) -> str:
    """Body3D's parameters as `body3d.calibrated()` builds them, the calibrated ones marked so."""
    body, fitted = body3d.calibrated(), json.loads(body3d.CALIBRATION.read_text())["body"]
    rows = [(label, shown(body), "calibrated" if set(names) <= set(fitted) else source.format(gap=f"{200 * body.gap:g}"))
            for names, label, shown, source in BODY3D]
    rows.append(("physics step", f"{1000 * body3d.TIMESTEP:g} ms", "checked against 0.5 ms"))
    return _table("| parameter | value | source |", rows)


def calibration_3d(root: Path = ROOT) -> str:
    """calibration3d.json's fitted parameters within the box calibrate_3d.py searches, and its
    residuals against the paper's passive gait."""
    spec = importlib.util.spec_from_file_location("calibrate_3d", root / "recipes" / "biped" / "calibrate_3d.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    fit = json.loads(body3d.CALIBRATION.read_text())
    box = _table("| parameter | fitted | searched |",
                 [(f"`{name}`", f"{fit['body'][name]:.4f}", f"{low:g} - {high:g}") for name, low, high in script.FITTED])
    residuals = _table("| the paper | target | the model | residual |",
                       [(row["what"], f"{row['paper']:g} {row['unit']}", f"{row['model']:.4f} {row['unit']}",
                         f"{100 * row['residual']:+.1f} %") for row in fit["targets"]])
    return (f"`{body3d.CALIBRATION.relative_to(root).as_posix()}`, from {fit['evaluations']} walks of "
            f"{script.STEPS} steps down {fit['ramp']:g} rad:\n\n{box}\n\n{residuals}")


def _default(value) -> str:
    if hasattr(value, "model_dump"):
        return "`{" + ", ".join(f"{k}: {v:g}" for k, v in value.model_dump().items()) + "}`"
    if value is None or isinstance(value, bool):
        return {None: "none", True: "true", False: "false"}[value]
    return f"{value:g}"


def learner_options() -> str:
    """ActorCriticConfig's options with their defaults."""
    rows = []
    for name, (unit, source) in OPTIONS.items():
        shown = _default(ActorCriticConfig.model_fields[name].default)
        rows.append((f"`{name}`", f"{shown} {unit}" if unit else shown, source))
    return _table("| option | default | source |", rows)


#: the sections computed from the code and its calibration files alone
PARAMETERS = {"frontal-parameters": frontal_parameters, "frontal-calibration": frontal_calibration,
              "body3d-parameters": body3d_parameters, "calibration-3d": calibration_3d,
              "learner-options": lambda root: learner_options()}


def reproduction(root: Path, folder: str = "results/biped") -> str:
    """The report's tables (its headings one level down, under the page's own), headed by the
    day, the machine and its load when they were written."""
    report = root / folder / "report" / "biped.md"
    if not report.exists():
        raise SystemExit(f"{report}: no biped report; run bash recipes/biped/reproduce.sh first")
    runs = sum(1 for _ in (root / folder).glob("*/seed-*/log.jsonl"))
    head = (f"Computed {date.today().isoformat()} by `bash recipes/biped/reproduce.sh` on {machine()}, "
            f"{load_average()} when the tables were written; {runs} runs.")
    return f"{head}\n\n" + re.sub(r"(?m)^## ", "#### ", report.read_text().strip())


def parameters(root: Path = ROOT) -> None:
    """Write the sections computed from the code and its calibration files alone."""
    doc = root / "docs" / "biped.md"
    for section, render in PARAMETERS.items():
        replace_section(doc, section, render(root), SCRIPT)
    print("updated", doc, "(the parameter tables)")


def main(root: Path = ROOT) -> None:
    """Write the reproduction's sections and their witnesses."""
    doc = root / "docs" / "biped.md"
    for section, (folder, name, runs) in SECTIONS.items():
        replace_section(doc, section, reproduction(root, folder), SCRIPT)
        witness.write(root / "recipes" / "biped" / name, doc, [section], SCRIPT,
                      {root / run: made_by for run, made_by in runs.items()}, root)
    print("updated", doc)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parameters", action="store_true", help="the parameter tables alone")
    args = parser.parse_args()
    parameters()
    if not args.parameters:
        main()
