"""Regenerates the generated sections of docs/soft_arm.md: the plant's parameters with their
sources, its calibration table and measurements (from the committed plant), the CPG's
embedding weights, and, when recipes/soft_arm/reproduce.sh has run, the
reproduction's tables (the report of results/soft_arm) with the figures the page shows, and
the reproduction's witness (recipes/soft_arm/witness.json, gaitctl/apps/witness.py).

    python recipes/soft_arm/update_docs.py                  # from the repository root
    python recipes/soft_arm/update_docs.py --plant-only     # all but the reproduction
"""

from __future__ import annotations

import argparse
import shutil
import sys
from datetime import date
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.apps import witness  # noqa: E402
from gaitctl.report.docsections import load_average, machine, replace_section  # noqa: E402
from gaitctl.systems.soft_arm import calibrate, measure  # noqa: E402
from gaitctl.systems.soft_arm.plant import Plant  # noqa: E402

DOC = ROOT / "docs" / "soft_arm.md"
SCRIPT = "recipes/soft_arm/update_docs.py"
RESULTS = ROOT / "results" / "soft_arm"
#: the runs whose first trials tests/test_reproduction_witness.py re-runs, with how reproduce.sh
#: makes them: the double loop's babbling and first bootstrapped iteration with the per-phase
#: ridge ensemble (the plant, CPG, babbling, bootstrapping and PSO of every variant, at a
#: fraction of the suite's time that the paper's MLP ensemble's training alone would take)
WITNESSED = {RESULTS / "trajectory" / "ridge-ensemble" / "seed-1": {"campaign": "recipes/campaigns/soft_arm_trajectory.yaml"}}


def parameters_table(plant: Plant = Plant()) -> str:
    """The nonlinear plant's parameters, each value read from `plant` beside its source."""
    arm, valves = plant.geometry, plant.valves
    offsets, tilt = arm.chamber_offsets_deg, plant.tilt_deg
    rows = [
        ("module lengths L, chamber directions",
         f"{', '.join(f'{v:g}' for v in arm.lengths_mm)} mm; {offsets[0]:g} + 120 j deg, distal turned by "
         f"{offsets[1] - offsets[0]:g} deg", "assumed (the paper gives no dimensions)"),
        ("dead time tau_d", f"{arm.transport_delay_s:g} s",
         "assumed: a few metres of line (about 10 ms at the speed of sound) and the valves' switching"),
        ("supply P_s", f"{valves.supply_kpa:g} kPa", "assumed: a shop-air supply above the chambers' 90 kPa"),
        ("sonic conductance C", f"{valves.conductance_l_s_bar:g} l/(s bar)", "**fitted** to the pneumatic delay (table below)"),
        ("critical ratio b", f"{valves.critical_ratio:g}", "ISO 6358-1, a typical small valve"),
        ("volume V, rated flow q_max, polytropic n",
         f"{valves.volume_l:g} l, {valves.flow_limit_l_s:g} l/s, {valves.polytropic:g}"
         + (" (isothermal)" if valves.polytropic == 1 else ""),
         "assumed: a chamber and its line; a small proportional valve"),
        ("bending gain g", f"{', '.join(f'{v:g}' for v in plant.bend_rad_per_kpa)} rad/kPa",
         "assumed: about the linear arm's bend at 20-40 kPa"),
        ("coupling c", f"{plant.coupling:g}",
         f"assumed: a neighbour at 90 kPa takes {100 * (1 - 1 / (1 + plant.coupling)):.0f} % off a chamber's push "
         "(the paper: \"three coupled pneumatic chambers\")"),
        ("stiffening kappa, saturation a_max", f"{plant.stiffening_per_kpa:g} /kPa, {plant.saturation_rad:g} rad",
         f"assumed: k = {1 + plant.stiffening_per_kpa * 90 / 3:g} with one chamber at 90 kPa; no module bends past "
         f"about {np.degrees(plant.saturation_rad):.0f} deg (fabric reinforcement)"),
        ("gravity w, mount tilt t_g", f"{plant.gravity:g}, " + (f"{tilt[0]:g} deg towards +x" if tilt[1] == 0
                                                               else f"{tilt[0]:g} deg in x, {tilt[1]:g} deg in y"),
         "assumed: the arm hangs from its mount, a little off plumb"),
        ("play r", f"{arm.play_kpa:g} kPa times the nonlinear gain g_i, a radius of bend; in chamber pressure wider, as "
         "coupling and stiffening lower the bend's incremental gain (the measurements' play radius row)", "assumed"),
        ("viscous share alpha, relaxation tau_v", f"{plant.viscous_share:g}, {plant.relax_s:g} s",
         "assumed: silicone relaxes over tenths of a second"),
        ("first mode w1, z1", f"{plant.natural_rad_s:g} rad/s, {plant.damping:g}", "w1 **fitted** to the resonance; z1 assumed"),
        ("second mode w2, z2, share beta", f"{plant.second_rad_s:g} rad/s, {plant.second_damping:g}, {plant.second_share:g}",
         f"assumed: a second mode {plant.second_rad_s / plant.natural_rad_s:.1f}x the first (a uniform cantilever's is 6x)"),
        ("whip c_w, elongation g_e", f"{arm.whip:g}, {arm.elongation_per_kpa:g} /kPa", "assumed (the linear arm's)"),
        ("forcing sigma", f"{plant.forcing_rad:g} rad per 10 ms sample (scaled by sqrt(0.01 s / dt))",
         "assumed; the tips' motion it causes is the measurements' process noise rows"),
        ("sag s, tau_s", f"{100 * plant.sag:g} %, {plant.sag_s:g} s",
         "assumed: the paper's session-long drop over tens of minutes (it drops Z; here it also shrinks XY)"),
        ("fatigue f_max, W_0", f"{100 * plant.fatigue:g} %, {plant.fatigue_kpa_s:g} kPa s",
         f"assumed: softening of the elastomer with use (Mullins-like), at most f_max, half of it after W_0 "
         f"({plant.fatigue_kpa_s / 45 / 60:g} min at 45 kPa in every chamber)"),
        ("regulator drift o", f"{plant.drift_kpa_per_sqrt_min:g} kPa per sqrt(min)",
         "assumed: a regulator's zero walking a few tenths of a kPa"),
        ("tracker noise", f"{plant.noise_mm:g} mm", "Vicon-class motion capture"),
    ]
    return "| parameter | value | source |\n|---|---|---|\n" + "".join(f"| {n} | {v} | {s} |\n" for n, v, s in rows)


def embedding_weights() -> str:
    """Eq. 7-8's weights at a crossing and what they leave of a pattern alternating phase by
    phase, from the commands `cpg.crossing_commands` makes of a unit impulse and of that pattern."""
    from gaitctl.systems.soft_arm import cpg

    def at_crossings(pattern: np.ndarray) -> np.ndarray:
        """One command's values (K,) played for three cycles: the middle cycle's crossings."""
        return cpg.crossing_commands(np.tile(pattern, (3, 1, 1)))[cpg.K:2 * cpg.K, 0]

    weights = at_crossings(np.eye(cpg.K)[0])
    alternating = at_crossings((-1.0) ** np.arange(cpg.K))
    terms = [f"{weights[0]:.3f} mu[k]"] + [f"{weights[n]:.3f} (mu[k-{n}] + mu[k+{n}])" for n in range(1, cpg.K // 2)]
    return (f"The embedding at a crossing (eq. 7-8, `cpg.crossing_commands`, K = {cpg.K}): u = {' + '.join(terms)} "
            f"+ {weights[cpg.K // 2]:.3f} mu[k+{cpg.K // 2}]; a pattern alternating phase by phase reaches the "
            f"crossings at {100 * np.abs(alternating).max():.1f} % of its amplitude.\n")


def shown_figures() -> dict[str, tuple[str, ...]]:
    """The report's figures the page shows, by the name the page gives them: each the first of
    its candidates the report drew. The reach figures are the variant reach.yaml runs (the
    trust-region support term), Fig. 7 the reuse runs of reuse.yaml's."""
    import yaml

    from gaitctl.systems.soft_arm.figures import file_name
    from gaitctl.systems.soft_arm.results import BASELINE, Group, variant

    def recipe_variant(name: str) -> str:
        return variant(yaml.safe_load((ROOT / "recipes" / "soft_arm" / name).read_text())["optimiser"])

    loop = Group("double_loop", "select-last-three", BASELINE)
    reach = Group("reach-1", "select-last-three", recipe_variant("reach.yaml"))
    reuse = Group("reach", "select-competent-three", recipe_variant("reuse.yaml"))
    shown = {f"soft_arm_{figure}_double_loop.png": (file_name(figure, loop),)
             for figure in ("fig3", "fig2", "fig4", "fig6", "variants")}
    return {**shown, "soft_arm_fig3_reach.png": (file_name("fig3", reach),),
            "soft_arm_fig5_reach.png": (file_name("fig5_reach", reach),),
            "soft_arm_fig7_reuse.png": (file_name("fig7_reuse", reuse),)}


def reproduction() -> str | None:
    """The report of every run under results/soft_arm, with where and when it was computed."""
    from gaitctl.report import find_runs
    from gaitctl.report.run import load_run
    from gaitctl.systems.soft_arm import report

    found = report.extract([load_run(d) for d in find_runs(str(RESULTS))]) if RESULTS.exists() else None
    if found is None:
        return None
    out = RESULTS / "report"
    out.mkdir(parents=True, exist_ok=True)
    drawn = {path.name for path in report.figures(found, out)}
    for shown, candidates in shown_figures().items():
        made = next((name for name in candidates if name in drawn), None)
        if made is None:
            print(f"docs/{shown} left as it was: the report drew none of {', '.join(candidates)}", file=sys.stderr)
        else:
            shutil.copy(out / made, ROOT / "docs" / shown)
    head = (f"Computed {date.today().isoformat()} by `bash recipes/soft_arm/reproduce.sh` on {machine()}, "
            f"{load_average()} when the tables were written; {len(found.runs)} runs.")
    body = report.markdown(found).split("\n", 1)[1]  # the page has its own heading
    return f"{head}\n{body.replace('### ', '#### ')}"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--plant-only", action="store_true", help="only the calibration and the measurements")
    args = parser.parse_args(argv)
    replace_section(DOC, "parameters", parameters_table(), SCRIPT)
    replace_section(DOC, "embedding weights", embedding_weights(), SCRIPT)
    replace_section(DOC, "calibration table", calibrate.calibration_table(), SCRIPT)
    replace_section(DOC, "measurements", measure.measurements_table(), SCRIPT)
    if args.plant_only:
        return
    body = reproduction()
    if body is None:
        raise SystemExit(f"{RESULTS}: no soft arm runs; run bash recipes/soft_arm/reproduce.sh first")
    replace_section(DOC, "reproduction", body, SCRIPT)
    witness.write(ROOT / "recipes" / "soft_arm" / "witness.json", DOC, ["reproduction"], SCRIPT, WITNESSED, ROOT)


if __name__ == "__main__":
    main()
