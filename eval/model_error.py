"""Model error: every policy on vehicles it was never trained or tuned on.

Example::

    python -m eval.model_error --policies pd,pid,ppo,sac --suite train-heldout --episodes 300 \\
        --workers 2 --out reports/model_error

Each variant of :data:`VARIANTS` scales one group of the numbers of the vehicle the suite flies
(the MPF vehicle every policy was trained and tuned on, ``chute_env.params``, unless the suite's
env names its own): the canopy's drag
coefficient C_D,0, its lift slope k_CL (C_L alpha) or pitching-moment slope k_Cm (C_m alpha),
both riser lengths, or the canopy's mass and inertia.  The training randomisation's drag
dispersion scales C_D, C_L and C_m *together* (``Dispersion.drag``, 3 sigma 10 %); an error in
one coefficient alone, in the riser geometry or in the canopy's mass is never seen in training.
The magnitudes are representative of a pre-flight aerodynamic database of a disk-gap-band canopy
(drag known to about 10-15 %, the slopes to tens of %) and of rigging tolerances; they are this
module's choice, stated here, not published figures.

Every policy flies the suite's first ``--episodes`` episodes (common random numbers: the same
winds, gusts, turbulence and dispersions) with the nominal vehicle and with each variant, as a
suite whose ``env`` adds ``vehicle`` (the JSON form of ``chute_env.params.vehicle_from_dict``;
the env picks its physics step for that vehicle and checks it).  The figure per policy and
variant is the success loss: nominal success - variant success [points], the paired mean over
the episodes with its bootstrap 95 % interval (``eval.metrics.paired_differences``), beside the
variant's success and median miss.  Writes ``model_error.json`` (everything) and
``model_error.md`` (the table) to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from chute_env.envs.core import env_settings
from chute_env.params import vehicle_from_dict
from eval import api, metrics
from eval.commandline import (
    OutputKind,
    UsageError,
    check_backend,
    check_output,
    check_range,
    claim_output,
    command_main,
    description,
    staged_output,
)
from eval.options import (
    add_backend,
    add_episodes,
    add_out,
    add_policies,
    add_policy_timeout,
    add_progress,
    add_seed,
    add_suite,
    add_workers,
    parse_policies,
)
from eval.reports.evaluation import fmt
from eval.reports.render import markdown_row, markdown_table
from eval.suites import SuiteError, load_suite

PROG = "python -m eval.model_error"
OUTPUT = OutputKind(PROG, "model_error.json", ("model_error.json", "model_error.md"))
DEFAULT_POLICIES = "pd,pid,ppo,sac"
DEFAULT_EPISODES = 300
LOCAL_WORKERS_PER_CPU = 4
TARGET_LOSS_POINTS = 3.0  # issue 14: success loss against the nominal model at most 3 points


def _factors(component: str, names: tuple[str, ...], factor: float) -> dict:
    """``names`` of ``component`` scaled by ``factor`` (relative to the suite's own vehicle)."""
    return {component: dict.fromkeys(names, factor)}


_LENGTHS = ("upper_length_m", "lower_length_m")
_CANOPY_MASS = ("mass_kg", "inertia_kg_m2")
# variant -> {component: {field: factor}}: factors of the vehicle the suite flies (the MPF
# vehicle unless the suite's env names its own), so a variant is an error of *that* model
VARIANTS: dict[str, dict] = {
    "cd-15%": _factors("parachute", ("cd0",), 0.85),
    "cd+15%": _factors("parachute", ("cd0",), 1.15),
    "cla-30%": _factors("parachute", ("kcl_1_rad",), 0.70),
    "cla+30%": _factors("parachute", ("kcl_1_rad",), 1.30),
    "cma-30%": _factors("parachute", ("kcm_1_rad",), 0.70),
    "cma+30%": _factors("parachute", ("kcm_1_rad",), 1.30),
    "risers-20%": _factors("risers", _LENGTHS, 0.80),
    "risers+20%": _factors("risers", _LENGTHS, 1.20),
    "canopy-mass-25%": _factors("parachute", _CANOPY_MASS, 0.75),
    "canopy-mass+25%": _factors("parachute", _CANOPY_MASS, 1.25),
}


def variant_vehicle(suite_vehicle: dict | None, name: str) -> dict:
    """The JSON form of the vehicle variant ``name`` of the suite's vehicle (its overrides of
    the MPF vehicle, or none): the suite's overrides with the variant's fields scaled."""
    base = vehicle_from_dict(suite_vehicle or {})
    out = {component: dict(values) for component, values in (suite_vehicle or {}).items()}
    for component, scaled in VARIANTS[name].items():
        current = getattr(base, component)
        out.setdefault(component, {}).update(
            {field: getattr(current, field) * factor for field, factor in scaled.items()})
    return out


def variant_suite(suite, name: str):
    """``suite`` flown with variant ``name`` of its vehicle (a suite of its own name: no oracle
    results of the nominal vehicle apply to it)."""
    return replace(suite, name=f"{suite.name}@{name}", source=f"{suite.source}@{name}",
                   env={**suite.env, "vehicle": variant_vehicle(suite.env.get("vehicle"), name)})


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description=description(__doc__),
        epilog=f"Variants: {', '.join(VARIANTS)}. Example: {PROG} --policies pd,pid,ppo,sac "
               "--suite train-heldout --episodes 300 --workers 2")
    add_policies(parser, DEFAULT_POLICIES)
    add_suite(parser, api.DEFAULT_SUITE)
    add_episodes(parser, DEFAULT_EPISODES)
    parser.add_argument("--variants", default="all",
                        help=(f"comma-separated variants ({', '.join(VARIANTS)}) or all. "
                              "Default: all").replace("%", "%%"))  # argparse %-formats help
    add_seed(parser, note="also the seed of the bootstrap")
    add_workers(parser, LOCAL_WORKERS_PER_CPU)
    add_backend(parser)
    add_policy_timeout(parser)
    add_out(parser, Path("reports/model_error"))
    add_progress(parser)
    return parser


def validate(args: argparse.Namespace) -> tuple:
    """The suite, the policy specs and the variants; :class:`UsageError` for anything refused
    (each variant's env settings are built here, so a vehicle the env refuses stops the run
    before any episode flies)."""
    check_range("--episodes", args.episodes, 1)  # an ad-hoc suite's maximum: load_suite
    check_range("--seed", args.seed, 0)
    check_backend(args, LOCAL_WORKERS_PER_CPU)
    check_output(args.out, OUTPUT)
    names = list(VARIANTS) if args.variants.strip() == "all" else [
        v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in names if v not in VARIANTS]
    if not names or unknown:
        raise UsageError(f"--variants must name variants of {list(VARIANTS)} or all, got "
                         f"{args.variants!r}")
    try:
        suite = load_suite(args.suite, args.episodes, args.seed)
    except SuiteError as error:
        raise UsageError(f"--suite {args.suite}: {error}") from None
    specs = parse_policies(args)
    for name in names:
        try:
            env_settings("nominal", **variant_suite(suite, name).env)
        except ValueError as error:
            raise UsageError(f"variant {name}: {error}") from None
    claim_output(args.out)
    return suite, specs, names


def main(argv: list[str] | None = None) -> dict:
    """Fly every policy on the nominal vehicle and on each variant; returns model_error.json's
    content (tests call this directly)."""
    return command_main(PROG, build_parser(), argv, validate, run,
                        lambda args: f"nothing was written ({args.out} is as it was)")


def run(suite, specs, names: list[str], args: argparse.Namespace, command: str) -> dict:
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=len(suite.episodes) * len(specs) * (len(names) + 1), unit="episode",
                   desc="model error", file=sys.stderr)
    flown = {}
    try:
        for name in ["nominal", *names]:
            variant = suite if name == "nominal" else variant_suite(suite, name)
            flown[name] = api.evaluate(specs, variant, reference=specs[0], seed=args.seed,
                                       workers=args.workers, backend=args.backend,
                                       ray_address=args.ray_address,
                                       progress=bar.update if bar else None)
    finally:
        if bar is not None:
            bar.close()
    result = summarize(flown, names, args.seed)
    result.update(command=command,
                  suite={"name": suite.name, "sha256": suite.sha256,
                         "episodes": len(suite.episodes)},
                  variants={n: variant_vehicle(suite.env.get("vehicle"), n) for n in names},
                  target_loss_points=TARGET_LOSS_POINTS)
    with staged_output(args.out, OUTPUT) as staging:
        (staging / "model_error.json").write_text(json.dumps(result, indent=2) + "\n")
        (staging / "model_error.md").write_text(markdown(result))
    print(markdown(result), file=sys.stderr)
    return result


def summarize(flown: dict, names: list[str], seed: int) -> dict:
    """Per policy: the nominal success and median miss, and per variant its success, median
    miss and the paired success loss (nominal - variant, points) with its 95 % interval."""
    nominal = flown["nominal"]
    policies = {}
    for k, policy in enumerate(nominal.rows):
        base = nominal.summary["policies"][policy]
        variants: dict[str, dict] = {}
        for j, name in enumerate(names):
            other = flown[name]
            paired = metrics.paired_differences(other.rows[policy], nominal.rows[policy],
                                                seed=seed + 1000 * k + j)["success"]
            summary = other.summary["policies"][policy]
            variants[name] = {
                "success_rate": summary["success_rate"], "miss_p50_m": summary["miss_p50_m"],
                "numerical_failures": summary.get("numerical_failures", 0),
                "loss_points": 100.0 * paired["mean"],
                "loss_ci95_points": [100.0 * c for c in paired["ci95"]]}
        worst = max(variants, key=lambda n: variants[n]["loss_points"], default=None)
        policies[policy] = {
            "nominal": {"success_rate": base["success_rate"], "miss_p50_m": base["miss_p50_m"]},
            "variants": variants, "worst_variant": worst,
            "worst_loss_points": None if worst is None else variants[worst]["loss_points"]}
    return {"policies": policies}


def markdown(result: dict) -> str:
    names = list(result["variants"])
    policies = result["policies"]
    lines = [f"# Model error on {result['suite']['name']} ({result['suite']['episodes']} "
             "episodes)", "",
             "Success on each vehicle variant, and the paired success loss against the nominal "
             "vehicle in points (nominal - variant; 95 % bootstrap interval). Target: at most "
             f"{TARGET_LOSS_POINTS:g} points.", ""]
    rows = [["nominal", *(f"{100 * p['nominal']['success_rate']:.1f} %"
                          for p in policies.values())]]
    for name in names:
        cells = [name]
        for p in policies.values():
            v = p["variants"][name]
            low, high = v["loss_ci95_points"]
            cells.append(f"{100 * v['success_rate']:.1f} % ({v['loss_points']:+.1f} "
                         f"[{fmt(low, 1)}, {fmt(high, 1)}])")
        rows.append(cells)
    lines += markdown_table(["variant", *policies], rows)
    lines += ["", markdown_row(["worst loss", *(
        f"{fmt(p['worst_loss_points'], 1)} ({p['worst_variant']})"
        for p in policies.values())]), ""]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
