"""The reproduction's report: ``report.md`` and a self-contained ``report.html``, rendered
through ``eval.reports.render`` from the content of ``results.json`` alone (so a saved run can be
re-rendered), each item beside the paper's value (``eval.paper.published``) and the difference.

The differences section is computed: every statement in it follows from the results and the
thresholds below (:func:`differences`)."""

from __future__ import annotations

from pathlib import Path

from chute_env.envs.core import BODY_NAMES
from chute_env.params import STANDARD_GRAVITY_M_S2
from eval.paper import published as P
from eval.paper.experiments import (
    BASELINE_CASES,
    BASELINE_NAMES,
    GUST_DECAY_DELAY_S,
    WIND_SEARCH_TOL_M_S,
)
from eval.paper.figures import CAPTIONS
from eval.reports.render import (
    Block,
    Bullets,
    Figure,
    Heading,
    Para,
    Table,
    render_html,
    render_markdown,
)
from eval.stability import textbook_times

TITLE = "Reproduction of Trovarelli & Mooij, AIAA 2019-0665 (Sections III-V)"

# --- thresholds of the differences section -------------------------------------------------------
FUEL_MATCH_KG = 0.1  # our propellant "matches" the paper's within this
ISP_FIT_S = 5.0  # one Isp "fits both" propellant figures when their implied Isps are this close
LINEAR_RESIDUAL_FACTOR = 3.0  # the residual "follows from" the linear theory within this factor
T_D_ACCEPTANCE_S = 0.5  # the Fig. 6 delay-time acceptance (tests/test_paper.py)
ALIKE_RTOL = 0.10  # two gust-decay RMS values within 10 % "respond alike"
MUCH_BETTER_RATIO = 0.7  # "much more efficiently": an RMS below 70 % of both others
PERIOD_CONSISTENT_RTOL = 1e-3  # a printed period consistent with the printed omega and zeta


def _pct(ours: float, paper: float) -> str:
    return f"{100.0 * (ours / paper - 1.0):+.1f} %" if paper else "-"


def _period_from_printed() -> float:
    """Table 4's period recomputed from its own printed omega and zeta."""
    return textbook_times(P.TABLE4.omega_rad_s, P.TABLE4.zeta).period_s


def _compare(a: float, b: float) -> str:
    """How a gust-decay RMS a compares with b."""
    if abs(a / b - 1.0) <= ALIKE_RTOL:
        return "alike"
    return "better damped" if a < b else "worse damped"


def differences(r: dict) -> list[str]:
    """The items that do not reproduce exactly, with numbers; each verdict computed."""
    fig6 = {row["offset_m"]: row for row in r["fig6"]}
    linear = {row["offset_m"]: row for row in r["fig6_linear_prediction"]}  # Eq. 12 model
    decay = {(d["l_pc_bs_m"], d["l_bs_pl_m"]): d["rms_after_gust_deg"] for d in r["riser_decay"]}
    peaks = {(d["l_pc_bs_m"], d["l_bs_pl_m"]): d["peak_excursion_deg"] for d in r["riser_sweep"]}
    small, large = min(P.FIG6_FUEL_KG), max(P.FIG6_FUEL_KG)

    implied_isp = {o: fig6[o]["impulse_n_s"] / (P.FIG6_FUEL_KG[o] * STANDARD_GRAVITY_M_S2)
                   for o in (small, large)}
    fuel_off = {o: fig6[o]["fuel_kg"] - P.FIG6_FUEL_KG[o] for o in (small, large)}
    fuel_words = [f"the {o:g} m case matches" if abs(fuel_off[o]) <= FUEL_MATCH_KG
                  else f"the {o:g} m case is {fuel_off[o]:+.2f} kg off" for o in (small, large)]
    one_isp = abs(implied_isp[large] - implied_isp[small]) <= ISP_FIT_S
    propellant = (
        f"**Fig. 6 propellant.** Impulse {fig6[small]['impulse_n_s']:.0f} N s ({small:g} m) and "
        f"{fig6[large]['impulse_n_s']:.0f} N s ({large:g} m): the paper's "
        f"{P.FIG6_FUEL_KG[small]:g} kg and {P.FIG6_FUEL_KG[large]:g} kg imply "
        f"Isp = {implied_isp[small]:.0f} s and {implied_isp[large]:.0f} s; with one Isp "
        f"({r['config']['isp_s']:g} s) {fuel_words[0]} and {fuel_words[1]}.  "
        + ("One Isp fits both." if one_isp else "No single Isp fits both (NOTES)."))

    ours_100, linear_100 = fig6[small]["final_offset_m"], linear[small]["final_offset_m"]
    follows = 1.0 / LINEAR_RESIDUAL_FACTOR <= ours_100 / linear_100 <= LINEAR_RESIDUAL_FACTOR
    paper_offset, paper_speed = P.FIG6_FINAL[small]
    residual = (
        f"**Fig. 6 residual at {small:g} m.** {ours_100:.2f} m and "
        f"{abs(fig6[small]['final_vy_m_s']):.2f} m/s vs the paper's 'in the order of "
        f"{paper_offset:g} m and {paper_speed:g} m/s'.  The linear closed loop of Eq. 12 over the "
        f"same descent time predicts {linear_100:.2f} m and "
        f"{abs(linear[small]['final_vy_m_s']):.2f} m/s, so "
        + ("a residual of this size follows from Table 4's omega and zeta; the paper's numbers are "
           "orders of magnitude, not measurements." if follows else
           f"the residual is not what Table 4's omega and zeta predict (more than a factor "
           f"{LINEAR_RESIDUAL_FACTOR:g} apart)."))

    td = [fig6[o]["t_d_s"] - P.FIG6_T_D_S[o] for o in P.FIG6_OFFSETS_M]
    side = ("systematically a little shorter" if max(td) < 0 else
            "systematically a little longer" if min(td) > 0 else "on both sides of the paper's")
    within = max(abs(d) for d in td) <= T_D_ACCEPTANCE_S
    delay = (f"**Fig. 6 delay times** are {min(td):+.2f} to {max(td):+.2f} s from the paper's, "
             f"{side} ({'within' if within else 'outside'} the {T_D_ACCEPTANCE_S:g} s "
             "acceptance).")

    backshell = {upper: decay[(upper, 5.0)][1] for upper in (0.0, 5.0, 10.0)}
    reproduced = backshell[5.0] < MUCH_BETTER_RATIO * min(backshell[0.0], backshell[10.0])
    peak_5m = peaks[(5.0, 5.0)][1]
    damping = (
        "**Fig. 4 damping.** The paper finds L_pc-bs = 5 m damps the backshell 'much more "
        "efficiently' than 0 m and 10 m, which respond alike.  Here the backshell RMS after the "
        f"gust is {backshell[0.0]:.2f} deg (0 m), {backshell[5.0]:.2f} deg (5 m), "
        f"{backshell[10.0]:.2f} deg (10 m): against 0 m, 5 m is "
        f"{_compare(backshell[5.0], backshell[0.0])} and 10 m "
        f"{_compare(backshell[10.0], backshell[0.0])}; the 5 m peak "
        f"is {peak_5m:.1f} deg vs 'does not go beyond {P.FIG4_BACKSHELL_PEAK_5M_DEG:g} deg' "
        f"({'within' if peak_5m <= P.FIG4_BACKSHELL_PEAK_5M_DEG else 'beyond'}).  "
        + ("Reproduced." if reproduced else
           "Not reproduced; the riser modes are the part of the model the paper describes least "
           "(Sec. II-C), and no printed number constrains them."))

    payload = [peaks[(0.0, lower)][2] for lower in (5.0, 10.0, 20.0)]
    trend = all(a > b for a, b in zip(payload, payload[1:]))
    fig5 = (f"**Fig. 5 peak.** The payload peak with L_bs-pl = 5 m is {payload[0]:.1f} deg (the "
            f"paper's text: 'up to {P.FIG5_PAYLOAD_PEAK_DEG:g} deg' there, but "
            f"{P.FIG3_PAYLOAD_PEAK_DEG:g} deg for the same case in Fig. 3's text); the trend with "
            f"the riser length is {'reproduced' if trend else 'not reproduced'}.")

    recomputed = _period_from_printed()
    consistent = abs(P.TABLE4.period_s / recomputed - 1.0) <= PERIOD_CONSISTENT_RTOL
    period = (f"**Table 4 period.** {P.TABLE4.period_s:g} s printed, {recomputed:.1f} s from the "
              f"printed omega and zeta ({'consistent' if consistent else 'inconsistent'}; ours "
              f"{r['table4']['period_s']:.1f} s).")
    return [propellant, residual, delay, damping, fig5, period]


# --- the document, section by section ----------------------------------------------------------
def _header(r: dict, runtime_s: float, argv: list[str]) -> list[Block]:
    cfg, g, lin = r["config"], r["gains"], r["linearisation"]
    dt = cfg["physics_dt_s"]
    return [
        Para(f"Command: `python -m eval.paper {' '.join(argv)}`; runtime {runtime_s:.1f} s on "
             f"{cfg['cpu_count']} CPU core(s).  Multibody runs go through "
             f"`gym.make(\"MarsParachute-v0\", randomization=\"nominal\", control_rate_hz="
             f"{cfg['control_rate_hz']:g})` (the PD is a zero-order hold at that rate, "
             f"approximating the paper's continuous law); physics step "
             f"{1e3 * dt['table6_5m_5m']:.2f} ms (Table 6, 5 m / 5 m risers), "
             f"{1e3 * dt['table5_0m_5m']:.2f} ms (Table 5, 0 m / 5 m), "
             f"{1e3 * dt['rigid']:.2f} ms (rigid body).  Propellant with Isp = {cfg['isp_s']:g} s "
             "(not given by the paper)."),
        Heading("Gains (Eq. 20), derived from Table 4"),
        Para(f"K_p = **{g['kp_n_m']:.4f} N/m**, K_d = **{g['kd_n_s_m']:.3f} N s/m** (not printed "
             "by the paper).  Derivation (`agents.gains` on `chute_env.linear`): the rigid-body "
             "model is linearised numerically at Eq. 12 (y = 0, z = 1000 m, theta = gamma = "
             "-90 deg, Vy = 0, Vz = -70 m/s, omega = 0; rho frozen at rho(1000 m) = "
             f"{lin['density_kg_m3']:.6f} kg/m^3, the z-column dropped so that rho and g do not "
             f"vary; m = m_g + m_a = {lin['inertial_mass_kg']:.2f} kg, I_tot = "
             f"{lin['inertia_kg_m2']:.1f} kg m^2).  With the rank-one feedback T = -K x, lambda "
             "is a closed-loop eigenvalue iff 1 + K (lambda I - A)^-1 B = 0, which is linear in "
             "(K_p, K_d): its real and imaginary parts at lambda = -zeta omega + i omega "
             f"sqrt(1 - zeta^2) (omega = {P.TABLE4.omega_rad_s:g} rad/s, zeta = "
             f"{P.TABLE4.zeta:g}) give the gains exactly, on the full 6-state model (no "
             "reduced-order approximation)."),
        Para("Sensitivity of the gains to the linearisation choices, and where the nominal gains "
             "put the horizontal pair at each alternative point:"),
        Table(["case", "K_p [N/m]", "K_d [N s/m]", "dK_p", "dK_d", "omega with nominal gains",
               "zeta with nominal gains"],
              [[s["case"], f"{s['kp_n_m']:.4f}", f"{s['kd_n_s_m']:.3f}",
                f"{s['kp_change_pct']:+.2f} %", f"{s['kd_change_pct']:+.2f} %",
                f"{s['nominal_gains_omega_rad_s']:.4f}", f"{s['nominal_gains_zeta']:.3f}"]
               for s in r["gain_sensitivity"]]),
        Para("K_p is set by omega^2 m and hardly moves; K_d fills the damping the aerodynamics "
             "does not provide, and the aerodynamic derivatives scale with rho |Vz|, so K_d is "
             "sensitive to the density and speed of the linearisation point (and zeta to the "
             "flight condition)."),
    ]


def _table3(r: dict) -> list[Block]:
    rows = []
    for row, printed in zip(r["table3"], r["table3_printed_v0"], strict=True):
        h = row["altitude_m"]
        tp, vp = P.TABLE3_PAPER[h]
        ts, vs = P.TABLE3_SPENCER[h]
        rows.append([f"{h:g}", f"{tp}", f"{row['t_s']:.1f}", _pct(row["t_s"], tp), f"{ts}",
                     f"{vp}", f"{row['vz_m_s']:.1f}", _pct(row["vz_m_s"], vp), f"{vs}",
                     f"{printed['t_s']:.1f} / {printed['vz_m_s']:.1f}"])
    return [
        Heading("Table 3: rigid-body MPF descent"),
        Para(f"Rigid model from z0 = {P.TABLE3_Z0_M:g} m, gamma0 = theta0 = "
             f"{P.TABLE3_GAMMA0_DEG:g} deg, V0 = {P.TABLE3_V0_M_S} m/s (NOTES: the printed "
             f"{P.TABLE3_V0_PRINTED_M_S:g} m/s contradicts the printed Vz0 = -175.3 m/s)."),
        Table(["h [m]", "t paper [s]", "t ours", "diff", "t Spencer", "Vz paper [m/s]", "Vz ours",
               "diff", "Vz Spencer",
               f"ours with V0 = {P.TABLE3_V0_PRINTED_M_S:g} m/s (t / Vz)"], rows),
    ]


def _open_loop_row(label: str, key: str, ol: dict, ola: dict, digits: int,
                   index: int | None = None) -> list[str]:
    ours = ol[key] if index is None else ol[key][index]
    analytic = ola[key] if index is None else ola[key][index]
    return [label, f"{ours:.{digits}f}", f"{analytic:.{digits}f}", _pct(analytic, ours)]


def _table4(r: dict) -> list[Block]:
    t4, ex, e24 = r["table4"], r["table4_exact_response"], r["table4_eq24"]
    paper4 = P.TABLE4.to_dict()
    ev = r["eigenvalues"]
    ol, ola = ev["open_loop"], ev["open_loop_eqs15_19"]

    def times_row(label: str, key: str, digits: int, exact: str) -> list[str]:
        return [label, str(paper4[key]), f"{t4[key]:.{digits}f}", _pct(t4[key], paper4[key]),
                exact, f"{e24[key]:.{digits}f}"]

    return [
        Heading("Table 4 and Eqs. 14-25: linearised rigid body"),
        Para(f"Numerical Jacobian vs Eq. 14 written out: max |difference| = "
             f"{ev['jacobian_max_abs_diff_eq14']:.2e} (every entry of Eq. 14 reproduced; B "
             "matches Eq. 22)."),
        Para("Open-loop eigenvalues (Sec. IV-A):"),
        Table(["eigenvalue", "numerical", "analytic (Eqs. 15-19)", "diff"], [
            _open_loop_row("lambda_Vz [1/s] (Eq. 15)", "lambda_vz_1_s", ol, ola, 5),
            _open_loop_row("lambda_Vy [1/s] (Eq. 16)", "lambda_vy_1_s", ol, ola, 5),
            _open_loop_row("Re lambda_theta [1/s] (Eq. 18)", "lambda_theta_1_s", ol, ola, 4, 0),
            _open_loop_row("Im lambda_theta [1/s] (Eq. 18)", "lambda_theta_1_s", ol, ola, 4, 1),
            _open_loop_row("omega_theta [rad/s] (Eq. 19)", "omega_theta_rad_s", ol, ola, 4),
            _open_loop_row("zeta_theta (Eq. 19)", "zeta_theta", ol, ola, 4),
            _open_loop_row("P_theta [s] (Eq. 19)", "period_theta_s", ol, ola, 4),
        ]),
        Para("Closed loop with the PD (Eqs. 20-25).  'ours' is from the numerical eigenvalues of "
             "A - B K; the textbook times are (1 + 0.7 zeta)/omega, (0.8 + 2.5 zeta)/omega, "
             "4.5 zeta/omega (as Table 4); 'exact' are measured on the linear closed-loop "
             "response to an initial offset (t_r from 90 % to 10 %, t_s the last entry in the "
             "5 % (2 %) band); 'Eq. 24' uses the paper's analytic eigenvalue with k1c, k2c, k3c "
             "(Im read with -Re^2)."),
        Table(["property", "paper", "ours", "diff", "exact linear response", "Eq. 24"], [
            times_row("omega_y [rad/s]", "omega_rad_s", 4, ""),
            times_row("zeta_y", "zeta", 4, ""),
            times_row("P_y [s]", "period_s", 1, ""),
            times_row("t_d [s]", "t_d_s", 2, f"{ex['t_d_s']:.2f}"),
            times_row("t_r [s]", "t_r_s", 2, f"{ex['t_r_s']:.2f}"),
            times_row("t_s [s]", "t_s_s", 2,
                      f"{ex['t_s_5pct_s']:.2f} ({ex['t_s_2pct_s']:.2f})"),
        ]),
        Para("Horizontal eigenvalue: numerical "
             f"{ev['horizontal'][0]:.5f} + {ev['horizontal'][1]:.5f}i, Eq. 24 "
             f"{ev['horizontal_eq24'][0]:.5f} + {ev['horizontal_eq24'][1]:.5f}i.  All "
             "closed-loop eigenvalues: "
             + ", ".join(f"{re:.4f}{im:+.4f}i" for re, im in ev["closed_loop"])
             + " (the attitude pair barely moves, as Sec. IV-B states).  The paper's "
             f"P = {P.TABLE4.period_s:g} s against its own omega and zeta: "
             f"2 pi / (omega sqrt(1 - zeta^2)) = {_period_from_printed():.1f} s."),
        Para("Eigenvalues along the rigid-body vertical descent from 6000 m at 100 m/s (the "
             "Tables 5/6 initial condition), linearised at each altitude with its own rho, g and "
             "Vz: `eigenvalues_trajectory.png`.  With the fixed gains the horizontal mode's zeta "
             "is lower at the start (higher Vz, lower rho) than at Eq. 12, which is why the "
             f"multibody's t_d in Fig. 6 ({P.FIG6_T_D_S[P.FIG6_OFFSETS_M[0]]:g} s) is shorter "
             f"than Table 4's {P.TABLE4.t_d_s:g} s."),
    ]


def _gust(r: dict) -> list[Block]:
    fig3 = r["fig3_gust"]["peak_excursion_deg"]
    cfg = r["config"]
    peaks = {b: _largest(r["turbulence"], b) for b in range(3)}
    return [
        Heading("Fig. 3: 20 m/s gust, open loop (Table 5 vehicle, 0 m / 5 m risers)"),
        Table(["body", "peak |theta + 90 deg| ours [deg]", "paper"], [
            ["parachute", f"{fig3[0]:.1f}", "-"], ["backshell", f"{fig3[1]:.1f}", "-"],
            ["payload", f"{fig3[2]:.1f}",
             f"~{P.FIG3_PAYLOAD_PEAK_DEG:g} ({fig3[2] - P.FIG3_PAYLOAD_PEAK_DEG:+.1f})"]]),
        Heading("Figs. 4 and 5: riser-length sweeps of the gust response"),
        Table(["L_pc-bs [m]", "L_bs-pl [m]", "peak parachute [deg]", "peak backshell",
               "peak payload", "RMS after the gust: parachute", "backshell", "payload"],
              [[f"{s['l_pc_bs_m']:g}", f"{s['l_bs_pl_m']:g}"]
               + [f"{v:.1f}" for v in s["peak_excursion_deg"]]
               + [f"{v:.2f}" for v in d["rms_after_gust_deg"]]
               for s, d in zip(r["riser_sweep"], r["riser_decay"], strict=True)]),
        Para(f"RMS of theta + 90 deg from {GUST_DECAY_DELAY_S:g} s after the canopy leaves the "
             "gust to the end of the descent: the damping of the gust oscillation."),
        Para(f"Paper (Sec. V-A): with L_pc-bs = 5 m the backshell excursion 'does not go beyond "
             f"{P.FIG4_BACKSHELL_PEAK_5M_DEG:g} deg'; a shorter L_bs-pl makes the payload "
             f"oscillation larger, 'up to {P.FIG5_PAYLOAD_PEAK_DEG:g} deg', but better damped; "
             "the parachute is marginally affected by either riser."),
        Heading(f"Sec. V-A: sinusoidal turbulence (A = {P.TURBULENCE_AMPLITUDE_M_S:g} m/s, "
                "Table 6 vehicle, open loop)"),
        Table(["omega [rad/s]", "parachute [deg]", "backshell [deg]", "payload [deg]"],
              [[f"{t['omega_rad_s']:g}"] + [f"{v:.2f}" for v in t["peak_excursion_deg"]]
               for t in r["turbulence"]]),
        Para("Resonances (largest peak): " + ", ".join(
            f"{BODY_NAMES[b]} at {peaks[b]['omega_rad_s']:g} rad/s "
            f"({peaks[b]['peak_excursion_deg'][b]:.1f} deg)" for b in range(3))
            + ".  Paper (read in rad/s, NOTES): parachute and backshell resonate near '10', the "
            f"payload near '1-5', the highest frequency ({P.TURBULENCE_KOLMOGOROV_RAD_S:g}) is "
            "harmless, the parachute's amplitude stays small.  Peaks are taken from "
            f"control-rate samples ({cfg['control_rate_hz']:g} Hz)."),
    ]


def _largest(turbulence: list[dict], body: int) -> dict:
    """The turbulence row with the body's largest peak: its resonance."""
    return max(turbulence, key=lambda row: row["peak_excursion_deg"][body])


def _fig6(r: dict) -> list[Block]:
    rows = []
    for row, descent in zip(r["fig6"], r["fig6_descent_s"], strict=True):
        off = row["offset_m"]
        td = P.FIG6_T_D_S[off]
        final = P.FIG6_FINAL.get(off)
        fuel = P.FIG6_FUEL_KG.get(off)
        rows.append([
            f"{off:g}", f"{td}", f"{row['t_d_s']:.2f}", f"{row['t_d_s'] - td:+.2f} s",
            f"{row['final_offset_m']:.2f}" + (f" (paper ~{final[0]:g})" if final else ""),
            f"{row['final_vy_m_s']:.2f}" + (f" (paper ~{final[1]:g})" if final else ""),
            f"{row['impulse_n_s']:.0f}",
            f"{row['fuel_kg']:.2f}" + (f" (paper {fuel:g})" if fuel is not None else ""),
            f"{row['saturated_s']:.1f} of {descent:.1f}"])
    return [
        Heading("Fig. 6: PD closed loop (Table 6 vehicle)"),
        Table(["y0 [m]", "t_d paper [s]", "t_d ours", "diff", "final offset [m]",
               "final Vy [m/s]", "impulse [N s]", "propellant [kg]", "saturated [s]"], rows),
        Para("Paper (Sec. V-B): at 100 m the residual is 'in the order of 1 m and 0.1 m/s' and "
             "the thrusters never saturate; at 900 m the vehicle is 'still 60 m away' with 'just "
             "above 5 m/s' and 'for half of the descent the thrusters are saturated'; propellant "
             "0.9 kg (100 m) and 7.1 kg (900 m) with an unstated Isp (NOTES: they imply 235 s and "
             "262 s; no single Isp fits both), so the impulse is the comparable number."),
    ]


def _fig7(r: dict) -> list[Block]:
    f7, wl = r["fig7_wind26"], r["largest_wind_m_s"]
    return [
        Heading(f"Fig. 7: {P.FIG7_WIND_M_S:g} m/s wind, {P.FIG7_OFFSET_M:g} m offset, PD"),
        Table(["quantity", "paper", "ours", "diff"], [
            ["theta_pc at the end [deg]", f"~{P.FIG7_THETA_PC_DEG:g}",
             f"{f7['final_theta_deg'][0]:.1f}",
             f"{f7['final_theta_deg'][0] - P.FIG7_THETA_PC_DEG:+.1f}"],
            ["theta_bs at the end [deg]", "tilted with the parachute",
             f"{f7['final_theta_deg'][1]:.1f}", ""],
            ["theta_pl at the end [deg]", "-", f"{f7['final_theta_deg'][2]:.1f}", ""],
            ["final offset [m]", "holds (thrust ~ balances the drag)",
             f"{f7['final_offset_m']:.1f}", ""],
            ["largest wind held [m/s]", f"{P.PAPER_LARGEST_WIND_M_S:g}", f"{wl['pd']:.2f}",
             f"{wl['pd'] - P.PAPER_LARGEST_WIND_M_S:+.2f}"],
        ]),
        Para(f"'Held': the payload ends the descent no farther from the target than its "
             f"{P.FIG7_OFFSET_M:g} m start (bisection to {WIND_SEARCH_TOL_M_S} m/s, wind pushing "
             "away from the target).  "
             f"PID: {wl['pid']:.2f} m/s; wind feed-forward PID: {wl['ff_pid']:.2f} m/s -- the "
             "limit is T_max against the parachute drag, whatever the control law."),
    ]


def _baselines(r: dict) -> list[Block]:
    pid = r["pid_gains"]
    cases = sorted({(b["offset_m"], b["wind_m_s"]) for b in r["baselines"]},
                   key=BASELINE_CASES.index)
    by_case = {(b["agent"], b["offset_m"], b["wind_m_s"]): b for b in r["baselines"]}
    rows = [[name] + [f"{by_case[name, o, w]['miss_distance_m']:.1f} "
                      f"({by_case[name, o, w]['fuel_kg']:.1f})" for o, w in cases]
            for name in BASELINE_NAMES]
    return [
        Heading("Stronger classical baselines"),
        Para(f"PID gains (closed-loop poles at Table 4's pair and at -omega): K_p = "
             f"{pid['kp_n_m']:.3f} N/m, K_d = {pid['kd_n_s_m']:.2f} N s/m, "
             f"K_i = {pid['ki_n_m_s']:.4f} N/(m s), integrating only while |Vy| <= 0.5 m/s "
             "(conditional integration) with saturation anti-windup.  Feed-forward PID: the same "
             f"plus T_ff = {r['wind_feedforward_n_per_m_s']:.2f} N/(m/s) x V_w scaled by "
             "rho |Vz| (wind observed: env option observe_wind=True, privileged).  Miss distance "
             "[m] at 1000 m (propellant [kg]):"),
        Table(["agent"] + [f"y0 {o:g} m, wind {w:g} m/s" for o, w in cases], rows),
    ]


def blocks(r: dict, figures: list[str], runtime_s: float, argv: list[str]) -> list[Block]:
    """The whole document from the results (``results.json``) and the figure file names."""
    return [
        *_header(r, runtime_s, argv), *_table3(r), *_table4(r), *_gust(r), *_fig6(r),
        *_fig7(r),
        Heading("Differences from the paper"), Bullets(differences(r)),
        *_baselines(r),
        Heading("Figures"), *(Figure(name, CAPTIONS[name.removesuffix(".png")])
                              for name in figures),
        Heading("Timings [s]"),
        Para(", ".join(f"{k} {v:.1f}" for k, v in r["timings_s"].items())),
    ]


def write_report(out: Path, r: dict, figures: list[str], runtime_s: float,
                 argv: list[str]) -> str:
    """``out/report.md`` and ``out/report.html``; returns the Markdown."""
    document = blocks(r, figures, runtime_s, argv)
    text = render_markdown(TITLE, document)
    (out / "report.md").write_text(text)
    (out / "report.html").write_text(render_html(TITLE, document, out))
    return text
