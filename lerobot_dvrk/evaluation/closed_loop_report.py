"""Closed-loop runs of several predictors over several trials, as one report: a dict for metrics.json
and markdown for results.md (what `lerobot-dvrk closed-loop` prints and writes).

Predictors are the policies (named by the caller) and the closed-loop baselines
(closed_loop_controllers), each run through the same closed loop on the same trials. A policy is only
interesting where it beats `hold` (the arm left where the disturbance takes it): the report says on how
many trials each policy's mean distance from the recorded path is below hold's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from lerobot_dvrk.evaluation.closed_loop_metrics import overall_metrics
from lerobot_dvrk.evaluation.closed_loop_runner import ClosedLoopResult

HOLD = "hold"
UNITS = {
    "PE": "mm (each command against the recorded command for the same sample)",
    "distance": "mm (arm 2's measured position against the recorded one, same sample)",
    "progress": "share of the recorded displacement covered along the trial's direction at the end",
    "start_s": "s, when the arm had covered 10% of the recorded displacement (recorded_start_s: the "
    "recording's)",
    "first_over_1mm_s": "s, when the distance first exceeded 1 mm (none: never)",
    "shortened, refused": "commands the robot's guard shortened to its per-step limit, and refused",
}


def build_report(
    results: Mapping[str, Sequence[ClosedLoopResult]], policies: Sequence[str], info: dict
) -> dict:
    """`results`: predictor name -> its result on every trial (same trials, same order); `policies`: which
    of the names are policies (the rest are baselines)."""
    predictors = {
        name: {"overall": overall_metrics([r.metrics for r in runs]), "per_trial": [r.metrics for r in runs]}
        for name, runs in results.items()
    }
    beats_hold = {}
    if HOLD in predictors:
        hold = {m["trial"]: m["distance_mean_mm"] for m in predictors[HOLD]["per_trial"]}
        for name in policies:
            per_trial = predictors[name]["per_trial"]
            wins = [m["trial"] for m in per_trial if m["distance_mean_mm"] < hold[m["trial"]]]
            beats_hold[name] = {"trials": wins, "of": len(per_trial), "all": len(wins) == len(per_trial)}
    return {
        **info,
        "units": UNITS,
        "policies": list(policies),
        "predictors": predictors,
        "beats_hold": beats_hold,
    }


def _number(value, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _row(label: str, m: dict) -> str:
    distance = " / ".join(_number(m[f"distance_{k}_mm"], 3) for k in ("mean", "max", "end"))
    return (
        f"| {label} | {_number(m['AvgPE_mm'], 4)} | {_number(m['MaxPE_mm'], 4)} | {distance} | "
        f"{_number(m['progress'], 2)} | {m.get('_start', '-')} | {_number(m['first_over_1mm_s'], 2)} | "
        f"{m['shortened']} / {m['refused']} |"
    )


HEADER = (
    "| {first} | AvgPE | MaxPE | distance mean / max / end | progress | {start} | first > 1 mm (s) | "
    "shortened / refused |\n|---|---|---|---|---|---|---|---|"
)


def markdown(report: dict) -> str:
    """The overall table (a row per predictor), the per-trial table, and how each policy fares against
    hold."""
    predictors = report["predictors"]
    lines = [
        f"Closed loop on trials {report['trials_spec']} of {report['dataset']}: PE and distances in mm.",
        "",
        HEADER.format(first="predictor (all trials)", start="start delay (s)"),
    ]
    for name, p in predictors.items():
        overall = dict(p["overall"], _start=_number(p["overall"]["start_delay_s"], 2))
        lines.append(_row(name, overall))
    lines += ["", HEADER.format(first="trial, predictor", start="start (s): loop / recorded")]
    for index, trial in enumerate(report["trials"]):
        for name, p in predictors.items():
            m = p["per_trial"][index]
            start = f"{_number(m['start_s'], 2)} / {_number(m['recorded_start_s'], 2)}"
            lines.append(_row(f"{trial}, {name}", dict(m, _start=start)))
    if report["beats_hold"]:
        lines.append("")
        for name, verdict in report["beats_hold"].items():
            trials = ", ".join(str(t) for t in verdict["trials"]) or "none"
            lines.append(
                f"- {name}: closer to the recorded path than hold (mean distance) on "
                f"{len(verdict['trials'])} of {verdict['of']} trials ({trials})."
            )
    return "\n".join(lines) + "\n"
