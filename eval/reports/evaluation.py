"""The evaluation report: figures, ``report.md`` and a self-contained ``report.html``.

Both documents are rendered from one list of blocks (headings, paragraphs, tables, figures,
code), so they always say the same thing.  The HTML embeds its images as base64 PNG data URIs and
has no script and no external resource: it opens offline in any browser.

Trajectory plots re-fly the few plotted episodes with the trajectory recorded (cheaper than
storing every trajectory); the re-flown miss distances are checked against the table.

Episodes with a numerical failure are left out of every figure and every miss, propellant and
attitude figure of the tables (``eval.metrics.flown``), and counted on their own line.

Every table names a policy that flew with privileged information "(privileged)"; the mission
table ranks those apart (P1, P2, ...), beside the clairvoyant oracle's row.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from chute_env.envs.mars_parachute import BODY_NAMES
from eval.metrics import (
    BAR_FUEL_INCREASE,
    BAR_MISS_P50_RATIO,
    BAR_NONINFERIORITY,
    BAR_SUCCESS,
    BAR_VERDICT,
    CLASSICAL_LAWS,
    SUCCESS_RADIUS_M,
    bar_description,
    classical_bar_description,
    column,
    flown,
)
from eval.reports.render import Code, Figure, Heading, Para, Table, render_html, render_markdown

if TYPE_CHECKING:
    from eval.api import EvaluationResult

FIGURE_DPI = 100
STYLES = ("-", "--", "-.", ":")
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#7f7f7f")


# --- figures ------------------------------------------------------------------------------------
def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=FIGURE_DPI)
    _pyplot().close(fig)


def dispersion_figure(path: Path, names: list[str], by_name: dict, winds: np.ndarray) -> None:
    plt = _pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.6), gridspec_kw={"width_ratios": [3, 2]})
    for k, name in enumerate(names):
        rows = flown(by_name[name])
        offset = column(rows, "final_offset_m")
        wind = winds[[r["episode"] for r in rows]]
        ax1.scatter(wind, offset, s=9, alpha=0.6, color=COLORS[k % len(COLORS)], label=name,
                    edgecolors="none")
        jitter = np.random.default_rng(k).uniform(-0.3, 0.3, offset.size)
        ax2.scatter(offset, k + jitter, s=7, alpha=0.5, color=COLORS[k % len(COLORS)],
                    edgecolors="none")
    for ax, horizontal in ((ax1, True), (ax2, False)):
        span = (ax.axhspan if horizontal else ax.axvspan)(-SUCCESS_RADIUS_M, SUCCESS_RADIUS_M,
                                                          color="#2ca02c", alpha=0.12, lw=0)
        span.set_label(f"±{SUCCESS_RADIUS_M:.0f} m (success)")
    ax1.set_yscale("symlog", linthresh=SUCCESS_RADIUS_M)
    ax1.set_xlabel("episode's constant wind [m/s]")
    ax1.set_ylabel("final lateral offset of the payload at 1000 m [m]")
    ax1.axhline(0.0, color="k", lw=0.6)
    ax1.legend(fontsize=8, loc="best", markerscale=2)
    ax1.set_title("landing dispersion against the wind")
    ax2.set_xscale("symlog", linthresh=SUCCESS_RADIUS_M)
    ax2.set_yticks(range(len(names)), names)
    ax2.set_xlabel("final lateral offset [m]")
    ax2.axvline(0.0, color="k", lw=0.6)
    ax2.set_title("final offsets per policy")
    _save(fig, path)


MISS_FLOOR_M = 1e-2  # a log axis: exact hits are drawn at 1 cm


def _miss_axis(ax, radius_label: str | None = None) -> None:
    """The shared x axis of the miss-distance figures: log scale with the success radius."""
    ax.axvline(SUCCESS_RADIUS_M, color="k", ls="--", lw=0.8, label=radius_label)
    ax.set_xscale("log")
    ax.set_xlabel("miss distance at 1000 m [m]")
    ax.grid(alpha=0.3)


def cdf_figure(path: Path, names: list[str], by_name: dict) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.6))
    for k, name in enumerate(names):
        miss = np.sort(column(flown(by_name[name]), "miss_distance_m"))
        p = np.arange(1, miss.size + 1) / len(by_name[name])  # a failure never reaches 1
        ax.step(np.maximum(miss, MISS_FLOOR_M), p, where="post", color=COLORS[k % len(COLORS)],
                label=name)
    _miss_axis(ax, f"{SUCCESS_RADIUS_M:.0f} m success radius")
    ax.set_ylabel("fraction of episodes")
    ax.set_ylim(0, 1.01)
    ax.legend(fontsize=8)
    ax.set_title("CDF of the miss distance")
    _save(fig, path)


def fuel_figure(path: Path, names: list[str], by_name: dict) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.6))
    for k, name in enumerate(names):
        rows = flown(by_name[name])
        ax.scatter(np.maximum(column(rows, "miss_distance_m"), MISS_FLOOR_M),
                   column(rows, "fuel_kg"), s=9, alpha=0.6, color=COLORS[k % len(COLORS)],
                   label=name, edgecolors="none")
    _miss_axis(ax)
    ax.set_ylabel("propellant [kg]")
    ax.legend(fontsize=8, markerscale=2)
    ax.set_title("propellant against miss distance")
    _save(fig, path)


def attitude_figure(path: Path, names: list[str], by_name: dict) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(11, 6.2), sharey="row")
    for row, (kind, label) in enumerate((("peak", "peak excursion [deg]"),
                                         ("rms", "RMS excursion [deg]"))):
        for b, body in enumerate(BODY_NAMES):
            ax = axes[row, b]
            data = [column(flown(by_name[n]), f"{kind}_attitude_{body}_deg") for n in names]
            parts = ax.boxplot(data, whis=(5, 95), showfliers=True, patch_artist=True,
                               flierprops={"markersize": 2, "alpha": 0.4})
            for k, patch in enumerate(parts["boxes"]):
                patch.set_facecolor(COLORS[k % len(COLORS)])
                patch.set_alpha(0.45)
            ax.set_xticks(range(1, len(names) + 1), names, fontsize=8)
            ax.grid(alpha=0.3, axis="y")
            if b == 0:
                ax.set_ylabel(label)
            if row == 0:
                ax.set_title(body)
    fig.suptitle("attitude excursion from vertical |theta + 90 deg| "
                 "(box: quartiles, whiskers: 5-95 %)")
    _save(fig, path)


def trajectory_figure(path: Path, title: str, traces: dict[str, dict]) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.2))
    payload = BODY_NAMES.index("payload")
    for k, (name, tr) in enumerate(traces.items()):
        style = {"color": COLORS[k % len(COLORS)], "ls": STYLES[k % len(STYLES)], "label": name}
        axes[0].plot(tr["y_m"][:, payload], tr["z_m"][:, payload], **style)
        axes[1].plot(tr["t_s"], tr["thrust_n"], lw=0.9, **style)
        axes[2].plot(tr["t_s"], np.degrees(tr["attitude_rad"][:, payload]), lw=0.9, **style)
    axes[0].axvspan(-SUCCESS_RADIUS_M, SUCCESS_RADIUS_M, color="#2ca02c", alpha=0.12, lw=0)
    axes[0].axvline(0.0, color="k", lw=0.6)
    axes[0].set_xlabel("payload lateral offset y [m]")
    axes[0].set_ylabel("payload altitude [m]")
    axes[1].set_xlabel("t [s]")
    axes[1].set_ylabel("lateral thrust [N]")
    axes[2].set_xlabel("t [s]")
    axes[2].set_ylabel("payload attitude from vertical [deg]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    _save(fig, path)


# --- selection ----------------------------------------------------------------------------------
def select_trajectories(names: list[str], by_name: dict, reference: str,
                        representative: int) -> list[tuple[int, str]]:
    """(episode, why) pairs: ``representative`` episodes at evenly spaced quantiles of the
    reference's miss distance, then the worst episode of each policy (duplicates merged), among
    the episodes without a numerical failure."""
    chosen: dict[int, list[str]] = {}
    ref = flown(by_name[reference])
    miss = column(ref, "miss_distance_m")
    order = np.argsort(miss, kind="stable")
    for k in range(representative if ref else 0):
        q = (k + 0.5) / representative
        i = ref[int(order[min(int(q * len(order)), len(order) - 1)])]["episode"]
        chosen.setdefault(i, []).append(f"{reference} miss at its {_ordinal(round(100 * q))} "
                                        "percentile")
    for name in names:
        rows = flown(by_name[name])
        if rows:
            worst = rows[int(np.argmax(column(rows, "miss_distance_m")))]["episode"]
            chosen.setdefault(worst, []).append(f"worst episode of {name}")
    return [(i, "; ".join(why)) for i, why in chosen.items()]


def _ordinal(n: int) -> str:
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


# --- the report ---------------------------------------------------------------------------------
def fmt(x: float, digits: int = 1) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _ci(entry: dict, digits: int = 1, scale: float = 1.0) -> str:
    if entry["mean"] is None:
        return "—"
    low, high = entry["ci95"]
    return (f"{fmt(scale * entry['mean'], digits)} [{fmt(scale * low, digits)}, "
            f"{fmt(scale * high, digits)}]")


# (heading, file, caption) of the figures drawn from the episode table
SUMMARY_FIGURES = (
    ("Landing dispersion", "figures/dispersion.png",
     "Landing dispersion. The model is planar, so the landing footprint is one-dimensional: "
     "left, each episode's signed final lateral offset of the payload at 1000 m against the "
     "episode's constant wind (the dominant disturbance); right, the offsets of each policy as "
     "a strip. Green band: the ±100 m success region. The offset axis is linear inside ±100 m "
     "and logarithmic outside (symlog), so both the band and the tails show."),
    ("Miss distance", "figures/miss_cdf.png",
     "Empirical CDF of the miss distance per policy (log axis); the dashed line is the 100 m "
     "success radius: its height is the success rate."),
    ("Propellant against miss distance", "figures/fuel_vs_miss.png",
     "Propellant used against the miss distance, one point per episode."),
    ("Attitude excursions", "figures/attitude.png",
     "Distributions of the peak (top) and RMS over the control steps (bottom) attitude "
     "excursion from vertical, per body and policy."),
)


def _bar_columns(reference: str) -> list[tuple]:
    """(criterion of :func:`eval.metrics.benchmark_bar`, header, value format) per column."""
    columns = [(f"success_wind_le_{limit:g}_m_s",
                f"success, |wind| ≤ {limit:g} m/s (≥ {100 * least:g} %)",
                lambda c: f"{100 * c['value']:.1f} % (n={c['episodes']})")
               for limit, least in BAR_SUCCESS]
    return columns + [
        ("miss_p50_ratio", f"miss p50 ratio (< {BAR_MISS_P50_RATIO:g})",
         lambda c: f"{c['value']:.2f}"),
        ("payload_excursion_p50_increase_deg", "Δ payload exc. p50 [deg] (≤ 0)",
         lambda c: f"{c['value']:+.1f}"),
        ("fuel_increase_on_reference_landed",
         f"fuel on {reference}-landed (≤ +{100 * BAR_FUEL_INCREASE:g} %)",
         lambda c: f"{100 * c['value']:+.1f} %")]


def _classical_columns(best: str) -> list[tuple]:
    """(criterion of :func:`eval.metrics.classical_bar`, header, value format) per column."""
    return [
        ("classical_success_noninferior",
         f"Δ success vs {best} [pp] (lower bound ≥ {100 * BAR_NONINFERIORITY:g})",
         lambda c: f"{100 * c['mean']:+.1f} (≥ {100 * c['value']:+.1f})"),
        ("classical_total_propellant_lower", f"Δ total propellant vs {best} [kg] (< 0)",
         lambda c: f"{c['value']:+.2f}"),
        ("classical_payload_excursion_lower", f"Δ payload exc. p50 vs {best} [deg] (< 0)",
         lambda c: f"{c['value']:+.1f}")]


def _percent(fraction: float | None) -> str:
    return "—" if fraction is None else f"{100 * fraction:.0f} %"


def _bar_cell(criterion: dict | None, value_format) -> str:
    if criterion is None or criterion["met"] is None:
        return "n/a"
    return f"{value_format(criterion)} {'✓' if criterion['met'] else '✗'}"


def label(name: str, policies: dict) -> str:
    """A policy's name in the tables: privileged ones say so."""
    return f"{name} (privileged)" if policies[name]["privileged"] else name


def _rate_ci(rate: float | None, ci: list) -> str:
    return "—" if rate is None else f"{100 * rate:.1f} % [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"


def _pair(a: float | None, b: float | None, digits: int = 1) -> str:
    return f"{fmt(a, digits)} / {fmt(b, digits)}"


def mission_blocks(names: list[str], summary: dict) -> list:
    """The mission table (ranked, the oracle's row beside the privileged ones) and the
    oracle-relative table, or the line saying there are no oracle results."""
    policies, oracle = summary["policies"], summary["oracle"]
    order = sorted(names, key=lambda n: (bool(policies[n]["privileged"]),
                                         int(policies[n]["rank"].lstrip("P"))))

    def versus(p: dict) -> str:
        v = p.get("versus_unguided")
        if v is None:
            return "(the row to beat)" if not p["guided"] else "—"
        m = v["mission_success"]
        return (f"{100 * m['mean']:+.1f} [{100 * m['ci95'][0]:+.1f}, {100 * m['ci95'][1]:+.1f}] "
                f"pt, {fmt(v['landed_mass_kg']['mean'], 1)} kg: "
                f"{'pays' if v['pays'] else 'does not pay'}")

    def row(n: str) -> list[str]:
        p = policies[n]
        reach = p.get("oracle_relative")
        return [p["rank"], label(n, policies),
                _rate_ci(p["mission_success_rate"], p["mission_success_ci95"]), versus(p),
                fmt(p["landed_mass_mean_kg"], 1),
                _pair(p["touchdown_miss_p50_m"], p["touchdown_miss_p95_m"]),
                f"{100 * p['success_rate']:.1f} %",
                _percent(reach and reach["reachable_success_rate"]),
                _pair(p["miss_p50_m"], p["miss_p95_m"]), fmt(p["fuel_mean_kg"], 2),
                _pair(p["divert_dv_p50_m_s"], p["divert_dv_p95_m_s"], 2),
                f"{p['divert_infeasible']} / {p['separation_unsafe']}",
                fmt(p["total_propellant_mean_kg"], 2)]

    rows = [row(n) for n in order if not policies[n]["privileged"]]
    if oracle["available"]:
        rows.append(_oracle_row(oracle["summary"]))
    rows += [row(n) for n in order if policies[n]["privileged"]]
    pd = summary["powered_descent"]
    blocks = [Heading("Mission figures"), Para(
        f"The mission at touchdown (`chute_env.mission`): after the hand-over the lander "
        f"separates, flies the backshell avoidance ({pd['avoidance_time_s']:g} s, "
        f"{pd['avoidance_dv_m_s']:g} m/s, out of the plane) and diverts for the remaining "
        f"{pd['divert_time_s']:g} s of its {pd['separation_to_touchdown_s']:g} s to touchdown "
        f"(InSight) at up to {pd['lateral_acceleration_m_s2']:.2f} m/s² of lateral "
        f"acceleration ({pd['engine_count']} × {pd['engine_thrust_n']:g} N engines, tilt ≤ "
        f"{pd['max_tilt_deg']:g}°), the minimum-fuel divert; an infeasible one flies the "
        f"least-miss divert. Mission success: separation safe (payload attitude ≤ "
        f"{pd['separation_attitude_deg']:g}° and swing rate ≤ {pd['separation_rate_deg_s']:g}°/s "
        f"at the hand-over), the lander's propellant within its "
        f"{pd['propellant_budget_kg']:g} kg budget, touchdown within "
        f"{pd['pinpoint_radius_m']:g} m (an infeasible divert: the target itself out of "
        f"reach); an episode cut off by the time limit never is. Landed "
        f"mass: the {pd['lander_mass_kg']:g} kg lander less its powered-descent propellant, "
        f"less, for a guided policy, the backshell thrusters ({pd['backshell_hardware_kg']:g} "
        f"kg) and the propellant loaded for them, at a fixed entry mass. vs zero: the paired "
        f"mission-success difference against `zero` (no thrust on the parachute, then the "
        f"divert) with its 95 % interval, and the paired landed-mass difference; a policy "
        f"pays where it lands more missions than `zero`, or the same missions on more landed "
        f"mass. Rank: by mission success, then landed mass; policies with privileged "
        f"information are ranked apart (P1, P2, ...). Hand-over miss: the paper's figure at "
        f"1000 m (the footprint is one-dimensional, so p50 / p95 are not a CEP)."
        + (f" The best classical law on the mission: {summary['best_classical_mission']} (the "
           f"yardstick a learned agent's mission is measured against)."
           if summary.get("best_classical_mission") else "")),
        Table(["rank", "policy", "mission success [95 % CI]", "vs zero",
               "landed mass mean [kg]", "touchdown miss p50 / p95 [m]",
               "hand-over success (≤ 100 m)", "success on reachable",
               "hand-over miss p50 / p95 [m]", "parachute propellant mean [kg]",
               "divert Δv p50 / p95 [m/s]", "infeasible diverts / unsafe separations",
               "system propellant mean [kg]"], rows)]
    limits = [f"≤ {e['separation_attitude_deg']:g}°, {e['separation_rate_deg_s']:g}°/s"
              if e["separation_attitude_deg"] < 180 else "none"
              for e in policies[order[0]]["separation_sensitivity"]]
    blocks += [Heading("Separation limits: sensitivity", 3), Para(
        "Mission success of the same hand-overs at other separation-safety limits (payload "
        "attitude from vertical and swing rate at the hand-over; the limits are assumptions, "
        "`chute_env.mission`)."),
        Table(["policy", *limits], [
            [label(n, policies), *(f"{100 * e['mission_success_rate']:.1f} %"
                                   for e in policies[n]["separation_sensitivity"])]
            for n in order])]
    if not oracle["available"]:
        return blocks + [Para(oracle["note"])]
    blocks.append(Para(
        f"{oracle['note']} The oracle row: the clairvoyant optimum (`eval.oracle`, it knows the "
        "whole episode in advance): its success is the fraction of episodes it lands within "
        f"{SUCCESS_RADIUS_M:g} m (the reachable ones), its propellant the least that lands "
        "within 100 m (mean over the reachable episodes); it stores no hand-over velocity, so "
        "it has no divert."))
    rows = []
    for n in order:
        r = policies[n]["oracle_relative"]
        rows.append([label(n, policies), str(r["episodes"]), str(r["reachable"]),
                     _rate_ci(r["reachable_success_rate"], r["reachable_success_ci95"]),
                     _pair(r["miss_regret_p50_m"], r["miss_regret_p95_m"]),
                     f"{fmt(r['fuel_over_oracle_100m_mean_kg'], 2)} "
                     f"(n={r['fuel_over_oracle_100m_episodes']})",
                     fmt(r["fuel_ratio_oracle_100m"], 2),
                     f"{fmt(r['fuel_over_oracle_own_miss_mean_kg'], 2)} "
                     f"(n={r['fuel_over_oracle_own_miss_episodes']})",
                     str(len(r["bound_violations"]))])
    blocks += [Heading("Against the oracle", 3), Para(
        "On the episodes with oracle results. Miss regret: policy miss − oracle miss. "
        "Propellant over the oracle at 100 m: policy propellant − the least propellant that "
        "lands within 100 m, on the episodes the policy lands (mean, and the ratio of the "
        "sums); at the policy's own miss: against the oracle's least propellant at the "
        "tightest radius it stores that holds the policy's miss (max(oracle miss, 1 m) or "
        "100 m). Both are ≥ 0 while the bound holds. Bound violations: episodes the policy "
        "lands closer than the oracle's miss − 0.5 m, or within a radius on less propellant "
        "than the oracle's least there (`eval.metrics.bound_violations`)."),
        Table(["policy", "episodes", "reachable", "success on reachable [95 % CI]",
               "miss regret p50 / p95 [m]", "propellant − oracle at 100 m, mean [kg]",
               "propellant / oracle at 100 m", "propellant − oracle at own miss, mean [kg]",
               "bound violations"], rows)]
    beaten = [f"{label(n, policies)}, {v}" for n in order
              for v in policies[n]["oracle_relative"]["bound_violations"]]
    if beaten:
        blocks.append(Para(
            f"**The oracle is not a bound on {len(beaten)} episode(s)**: a policy cannot beat "
            "the clairvoyant optimum, so the oracle's solve of these episodes is at fault "
            "(report it with the suite and episode): " + "; ".join(beaten) + "."))
    return blocks


def _outside_by(d: dict) -> str:
    """What puts a suite outside a training distribution: fields (episodes) and env settings."""
    from eval.api import setting_text

    parts = [f"{name} ({count})" for name, count in d["fields"].items()]
    parts += [f"env {name}: {setting_text(v['trained'])} → {setting_text(v['flown'])}"
              for name, v in d["env_settings"].items()]
    return ", ".join(parts) or "—"


def distribution_blocks(names: list[str], summary: dict) -> list:
    """Per policy that declares a training distribution (the learned agents): whether this suite
    lies inside it (``eval.api.training_distribution``); nothing when none declares one."""
    policies = summary["policies"]
    marked = [n for n in names if policies[n].get("distribution")]
    if not marked:
        return []
    rows = []
    for n in marked:
        d = policies[n]["distribution"]
        rows.append([label(n, policies), d["trained_on"],
                     "in" if d["in_distribution"] else "**out**",
                     f"{d['episodes_outside']} of {d['episodes']}", _outside_by(d)])
    return [Heading("Training distribution", 3), Para(
        "Whether this suite lies inside the distribution each learned agent (each policy that "
        "declares one) was trained on: an episode is outside where its conditions lie outside "
        "the support of the training randomization (what `draw_conditions` can draw from it, "
        "`Randomization.outside`; the thruster conditions count only where the agent flies the "
        "pulsed thrusters) or where the agent flies env settings it was not trained with (then "
        "every episode; its own control rate is no distribution matter). Out of distribution: "
        "some episode is outside. Outside by: the episodes outside by each field. The "
        "classical laws declare no training distribution."),
        Table(["policy", "trained on", "this suite", "episodes outside", "outside by"], rows)]


def causal_blocks(names: list[str], summary: dict) -> list:
    """The causal references of a flight suite (``eval.causal``): the reach of each reference,
    the 100 m circle's and the mission's, and per policy its reach at its own fix and the gap
    splits of its success and its mission success."""
    c = summary.get("causal")
    if c is None or (not c["available"] and c["note"].startswith("Not a flight suite")):
        return []
    blocks: list = [Heading("Causal references")]
    if not c["available"]:
        return blocks + [Para(c["note"])]
    refs, policies = c["references"], summary["policies"]

    def reach(r: dict) -> str:
        return _rate_ci(r["rate"], r["ci95"])

    lower = c["lower_bracket"]
    rows = [["truth from the start", "the winds from t = 0", reach(refs["start"]),
             reach(refs["mission_start"]), "upper bound of every policy"],
            [f"side relaxation (a constant {refs['side_fraction']:g} / "
             f"{refs['mission_side_fraction']:g} T_max toward the target until the fix)",
             "the side of the target before the fix, the truth after it",
             reach(refs["side"]), reach(refs["mission_side"]), "upper bracket (estimate)"],
            ["truth from the first fix, no thrust before", "the truth after the fix",
             reach(refs["first_fix"]), reach(refs["mission_first_fix"]), "reference"]]
    if c["policies"].get(lower):
        rows.append([f"lower bracket: `{lower}` at its own fix", "what the lander observes",
                     reach(c["policies"][lower]["reachable_at_fix"]),
                     reach(c["policies"][lower]["mission_reachable_at_fix"]),
                     f"achieved (its success: {100 * policies[lower]['success_rate']:.1f} %, "
                     f"mission success: {100 * policies[lower]['mission_success_rate']:.1f} %)"])
    blocks += [Para(
        f"What a policy could land with the information it has, on the {c['episodes']} "
        f"episodes flown (`eval/causal_results/`, from `{c['command']}`; oracle solves: "
        f"{c['oracle_solved']}). The 100 m circle is reachable where the continuity test with "
        "the truth certifies it (full thrust toward each side from that moment; the target "
        "between the two hand-over offsets, within 100 m) or the oracle landed it; the mission "
        "is reachable where a constant mean thrust (whole pulses, a level of "
        f"{', '.join(f'{v:g}' for v in c['mission_levels'])} T_max) flown with the truth from that "
        "moment ends in a hand-over the lander's divert turns into a mission success (the "
        "separation's safety included). An episode no test certifies is unresolved, not "
        "unreachable, so each reach is a lower bound of its own; the side relaxation's "
        "fraction is chosen per figure."),
        Table(["reference", "what it knows", "100 m circle reachable [95 % CI]",
               "mission reachable [95 % CI]", "kind"], rows)]
    split_rows = []
    for n in names:
        entry = c["policies"].get(n)
        if entry is None:
            continue
        for what, rate_key, reach_key, split_key in (
                ("success", "success_rate", "reachable_at_fix", "split"),
                ("mission", "mission_success_rate", "mission_reachable_at_fix",
                 "mission_split")):
            split = entry[split_key]
            split_rows.append([label(n, policies) if what == "success" else "", what,
                               f"{100 * policies[n][rate_key]:.1f} %", reach(entry[reach_key]),
                               *("—" if split[k] is None else f"{100 * split[k]:.1f}"
                                 for k in ("physics", "information", "before_fix",
                                           "after_fix"))])
    missing = [n for n in names if c["policies"].get(n) is None]
    if split_rows:
        blocks += [Heading("Gap split", 3), Para(
            "Where each policy's failures come from, in points of the episodes (the four sum "
            "to 100 % − the rate), for its success (the 100 m circle) and its mission success, "
            "each against its own reach: physics, 100 % − the truth's reach from the start; "
            f"information, that reach − the reach of `{lower}` at its fix (the stated "
            "observable-only law" + ("" if c["lower_bracket_cached"] else
                                     ": not cached, so these two terms are not split") +
            "); before-fix guidance, that − the policy's own reach at its fix; after-fix "
            "guidance and estimation (the separation included, on the mission), its reach at "
            "its fix − its rate. Estimates: a term is negative where a policy lands episodes "
            "the tests do not certify; the after-fix term credits the truth of the winds to "
            "come, which no lander has."),
            Table(["policy", "figure", "rate", "reachable at its own fix", "physics",
                   "information", "before-fix guidance", "after-fix guidance"], split_rows)]
    if missing:
        blocks.append(Para("No cached reach at the fix for " + ", ".join(missing) + f" "
                           f"(`{c['command']} --policies NAME` adds it)."))
    return blocks


def _oracle_row(o: dict) -> list[str]:
    return ["—", "oracle (clairvoyant bound on the hand-over miss, privileged)", "—", "—", "—",
            "—", f"{_percent(o['reachable_rate'])} (n={o['solved']})", "100 %",
            _pair(o["miss_p50_m"], o["miss_p95_m"]), fmt(o["fuel_100m_mean_kg"], 2), "—", "—",
            "—"]


def write_report(folder: Path, result: EvaluationResult, trajectories: int) -> None:
    """report.md, report.html and figures/ of an evaluation into ``folder``; ``trajectories``
    representative episodes re-flown and plotted besides each policy's worst."""
    from eval.runner import run_policies

    suite, specs, by_name, summary = result.suite, result.specs, result.rows, result.summary
    folder = Path(folder)
    figures = folder / "figures"
    figures.mkdir(exist_ok=True)
    names = [s.name for s in specs]
    reference = summary["reference"]
    policies = summary["policies"]
    winds = np.array([c.wind_m_s for c in suite.episodes])
    s = summary["suite"]

    dispersion_figure(figures / "dispersion.png", names, by_name, winds)
    cdf_figure(figures / "miss_cdf.png", names, by_name)
    fuel_figure(figures / "fuel_vs_miss.png", names, by_name)
    attitude_figure(figures / "attitude.png", names, by_name)

    picks = select_trajectories(names, by_name, reference, trajectories)
    traces = run_policies(specs, suite.episodes, workers=1, indices=sorted(i for i, _ in picks),
                          record=True)
    mismatch = []
    for spec, rows in zip(specs, traces):
        table = {r["episode"]: r for r in by_name[spec.name]}
        for r in rows:
            if abs(r["miss_distance_m"] - table[r["episode"]]["miss_distance_m"]) > 1e-6:
                mismatch.append(f"{spec.name} episode {r['episode']}")
    trace_by = {spec.name: {r["episode"]: r for r in flown(rows)}
                for spec, rows in zip(specs, traces)}
    trajectory_blocks = []
    for i, why in picks:
        misses = ", ".join(f"{n} {trace_by[n][i]['miss_distance_m']:.1f} m" if i in trace_by[n]
                           else f"{n} numerical failure" for n in names)
        title = f"episode {i}: {suite.labels[i]}"
        path = f"figures/trajectory_{i}.png"
        trajectory_figure(folder / path, title,
                          {n: trace_by[n][i]["trajectory"] for n in names if i in trace_by[n]})
        trajectory_blocks.append(Figure(path, f"Episode {i} ({why}): {suite.labels[i]}. "
                                              f"Miss distance: {misses}."))

    blocks: list = []
    blocks.append(Para(
        f"Suite **{s['name']}** (version {s['version']}, {s['episodes']} episodes, sha256 "
        f"`{s['sha256']}`, from `{s['source']}`): {s['description'] or 'user suite'}. "
        f"Every policy flew exactly the same episodes (common random numbers: each reset gets "
        f"the episode's complete condition dict, including gust, turbulence seed and "
        f"dispersions). Reference for the paired differences: **{reference}**."))
    blocks.append(Heading("Summary"))
    header = ["policy", "episodes", "success [95 % CI]", "miss mean [m]", "miss p50 [m]",
              "miss p95 [m]", "miss max [m]", "CVaR10 [m]", "fuel p50 [kg]", "fuel mean [kg]",
              "payload exc. p50 [deg]"]
    rows = []
    for n in names:
        p = policies[n]
        low, high = p["success_ci95"]
        rows.append([label(n, policies), str(p["episodes"]),
                     f"{100 * p['success_rate']:.1f} % [{100 * low:.1f}, {100 * high:.1f}]",
                     fmt(p["miss_mean_m"]), fmt(p["miss_p50_m"]), fmt(p["miss_p95_m"]),
                     fmt(p["miss_max_m"]), fmt(p["miss_cvar10_m"]), fmt(p["fuel_p50_kg"], 2),
                     fmt(p["fuel_mean_kg"], 2), fmt(p["payload_excursion_p50_deg"])])
    blocks.append(Table(header, rows))
    blocks.append(Para("Numerical failures: " + ", ".join(
        f"{n} {policies[n]['numerical_failures']}" for n in names) + " (excluded from the miss, "
        "propellant and attitude figures and from the paired differences of those metrics; "
        "counted as failures in the success rate)."))
    blocks.append(Para("Success: miss distance ≤ 100 m at the hand-over altitude (1000 m); "
                       "interval: Wilson score. CVaR10: mean miss of the worst 10 % of "
                       "episodes. Fuel: hydrazine mass from the impulse and the episode's Isp."))
    blocks += distribution_blocks(names, summary)
    blocks += mission_blocks(names, summary)
    blocks += causal_blocks(names, summary)
    others = [n for n in names if n != reference]
    if others:
        blocks.append(Heading(f"Paired differences against {reference}"))
        blocks.append(Para(f"Per episode, policy minus {reference} on the same conditions, "
                           "averaged; brackets: BCa bootstrap 95 % interval of the mean "
                           "(scipy.stats.bootstrap). Negative miss, fuel and excursion "
                           "differences favour the policy; a positive success difference "
                           "does. 'closer' is the fraction of episodes where the policy's miss "
                           "is smaller."))
        rows = []
        for n in others:
            d = policies[n]["paired_vs_reference"]
            rows.append([label(n, policies), _ci(d["miss_distance_m"]),
                         _ci(d["success"], 1, 100.0),
                         _ci(d["fuel_kg"], 2), _ci(d["payload_excursion_deg"]),
                         _ci(d["abs_lateral_speed_m_s"], 2),
                         _percent(d["miss_distance_m"]["lower_fraction"])])
        blocks.append(Table(["policy", "Δ miss [m]", "Δ success [pp]", "Δ fuel [kg]",
                             "Δ payload exc. [deg]", "Δ |lateral speed| [m/s]", "closer"],
                            rows))
        blocks.append(Heading(f"Benchmark bar against {reference}"))
        best = summary["best_classical"]
        against_best = (f" And against {best}: {classical_bar_description(best)}; {best} "
                        "itself is the yardstick (n/a)." if best else
                        " No classical law (" + ", ".join(CLASSICAL_LAWS) + ") was "
                        "flown without privileged information: the bar has no second part.")
        blocks.append(Para(
            f"What a learned agent must show against {reference} on the same episodes: "
            f"{bar_description(reference)}.{against_best} The bar is defined on held-out seeds "
            "of the train preset (the train-heldout suite); elsewhere it is for orientation. "
            "n/a: no episode qualifies."))
        columns = _bar_columns(reference) + (_classical_columns(best) if best else [])
        rows = []
        for n in others:
            bar = policies[n]["benchmark_bar"]
            cells = [_bar_cell(bar.get(key), value_format) for key, _, value_format in columns]
            parts = [BAR_VERDICT[bar["reference_met"]]]
            if best:
                parts.append(BAR_VERDICT[bar["classical_met"]])
            rows.append([label(n, policies), *cells, *parts, BAR_VERDICT[bar["all_met"]]])
        verdicts = [f"vs {reference}"] + ([f"vs best classical ({best})"] if best else [])
        blocks.append(Table(["policy", *(header for _, header, _ in columns), *verdicts,
                             "bar"], rows))
    blocks.append(Heading("Attitude excursion per body"))
    rows = []
    for n in names:
        p = policies[n]
        rows.append([label(n, policies)] + [f"{fmt(p[f'{b}_excursion_p50_deg'])} / "
                           f"{fmt(p[f'{b}_excursion_p95_deg'])} / {fmt(p[f'{b}_rms_p50_deg'])}"
                           for b in BODY_NAMES])
    blocks.append(Table(["policy"] + [f"{b}: peak p50 / p95 / RMS p50 [deg]"
                                      for b in BODY_NAMES], rows))
    blocks.append(Heading("Policies and their env settings"))
    rows = []
    for spec in specs:
        p = policies[spec.name]
        settings = ", ".join(f"{k}={v}" for k, v in sorted(p["env_kwargs"].items()))
        rows.append([label(spec.name, policies), spec.description, settings,
                     p["trained_on"] or "—"])
    blocks.append(Table(["policy", "what", "env settings", "trained on"], rows))
    blocks.append(Para("Each policy flies with its own env settings (a learned agent with those "
                       "it was trained with; the baselines with the env defaults). The "
                       "conditions come from the suite, never from the env's randomization."))

    for heading, path, caption in SUMMARY_FIGURES:
        blocks.append(Heading(heading))
        blocks.append(Figure(path, caption))
    blocks.append(Heading("Trajectories"))
    blocks.append(Para("Representative episodes (spread over the reference's miss distances) and "
                       "the worst episode of each policy, re-flown with the trajectory recorded: "
                       "payload path (lateral offset against altitude), commanded thrust, and "
                       "payload attitude."))
    if mismatch:
        blocks.append(Para("**Warning**: the re-flown trajectories differ from the table for "
                           + ", ".join(mismatch) + "."))
    blocks += trajectory_blocks

    v = summary["versions"]
    t = summary["timing"]
    blocks.append(Heading("Reproduce"))
    blocks.append(Para("Regenerate this report with:"))
    blocks.append(Code(summary["command"]))
    blocks.append(Para(f"Suite `{s['name']}` version {s['version']}, sha256 `{s['sha256']}` "
                       f"(the conditions flown are in `suite.json`). Versions: Python "
                       f"{v['python']} on {v['platform']}, git revision "
                       f"{v['git_revision'] or 'unknown'}, "
                       + ", ".join(f"{k} {val}" for k, val in v["packages"].items()) + "."))
    blocks.append(Para(f"Run time: {t['episodes']} episodes in {t['wall_s']:.1f} s "
                       f"({t['episodes_per_s']:.3g} episodes/s, backend {t['backend']}, "
                       f"{t['workers']} worker(s))."))

    title = f"Evaluation on the {s['name']} suite: {', '.join(names)}"
    (folder / "report.md").write_text(render_markdown(title, blocks))
    (folder / "report.html").write_text(render_html(title, blocks, folder))
