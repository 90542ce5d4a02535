"""The robustness table from the stored trials: python table.py [DIR] (default: this folder).

Rows: the paper's foam row; the stored best policy (rrtd3_decay seed 3) on the
base task (its stored evaluation and today's rerun) and on the foam part; IC
alone (stored ``ic`` row) and on the foam part. Success counts with Wilson 95 %
intervals, mean steps of the successes, end reasons; paired exact McNemar
tests (binomial on the discordant reset seeds) where two rows share seeds.
Writes DIR/table.json and prints the markdown table.
"""

import json
import sys
from pathlib import Path

from scipy.stats import binomtest

from precise_insert.experiments.report import end_reason_counts, success_interval

HERE = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent
STORED = Path("/work/runs30/s002_paper/runs")


def episodes(path: Path) -> list[dict]:
    rows = json.loads(path.read_text())
    return [{"seed": r.get("seed", r.get("reset_seed")), "steps": r["steps"],
             "success": bool(r["success"]), "end_reason": r["end_reason"]} for r in rows]


def row(label: str, eps: list[dict]) -> dict:
    k, n = sum(e["success"] for e in eps), len(eps)
    steps = [e["steps"] for e in eps if e["success"]]
    low, high = success_interval(k, n)
    return {"label": label, "successes": k, "episodes": n, "wilson95": [low, high],
            "mean_success_steps": sum(steps) / len(steps) if steps else None,
            "mean_steps": sum(e["steps"] for e in eps) / n, "end_reasons": end_reason_counts(eps)}


def mcnemar(a: list[dict], b: list[dict]) -> dict:
    sa = {e["seed"]: e["success"] for e in a}
    sb = {e["seed"]: e["success"] for e in b}
    common = sorted(set(sa) & set(sb))
    only_a = sum(sa[s] and not sb[s] for s in common)
    only_b = sum(sb[s] and not sa[s] for s in common)
    p = binomtest(only_a, only_a + only_b, 0.5).pvalue if only_a + only_b else 1.0
    return {"paired_seeds": len(common), "only_first": only_a, "only_second": only_b,
            "p_two_sided": p}


sources = {
    "policy_base_stored": ("Recurrent TD3 + decay, seed 3, base task (stored evaluation, "
                           "commit 1743822)", STORED / "rrtd3_decay/seed3/eval_episodes.json"),
    "policy_base": ("Recurrent TD3 + decay, seed 3, base task (today's code)",
                    HERE / "base/eval_episodes.json"),
    "policy_foam": ("Recurrent TD3 + decay, seed 3, foam part, no retraining",
                    HERE / "foam/eval_episodes.json"),
    "ic_base_stored": ("IC alone (nominal, no decay), base task (stored ic row)",
                       STORED / "ic/seed0/episodes.json"),
    "ic_foam": ("IC alone (nominal, no decay), foam part", HERE / "ic_foam/episodes.json"),
}
eps = {k: episodes(p) for k, (_, p) in sources.items() if p.exists()}
rows = {k: row(sources[k][0], v) for k, v in eps.items()}
pairs = {}
for a, b in (("policy_base_stored", "policy_base"), ("policy_base", "policy_foam"),
             ("policy_base_stored", "policy_foam"), ("ic_base_stored", "ic_foam"),
             ("ic_foam", "policy_foam")):
    if a in eps and b in eps:
        pairs[f"{a} vs {b}"] = mcnemar(eps[a], eps[b])
(HERE / "table.json").write_text(json.dumps({"rows": rows, "paired": pairs}, indent=1))

print("| row | inserted | Wilson 95 % | mean steps of successes | ends |")
print("|---|---|---|---|---|")
print("| paper (seed 002 §4.2.2), best policy, foam-wrapped object | 85/100 | – | 69 "
      "(original object 45) | – |")
for r in rows.values():
    s = "—" if r["mean_success_steps"] is None else f"{r['mean_success_steps']:.1f}"
    ends = ", ".join(f"{a} {b}" for a, b in r["end_reasons"].items())
    print(f"| {r['label']} | {r['successes']}/{r['episodes']} | "
          f"{r['wilson95'][0]:.1f}–{r['wilson95'][1]:.1f} % | {s} | {ends} |")
print()
for name, p in pairs.items():
    print(f"- {name}: {p['paired_seeds']} paired seeds, inserted only by the first "
          f"{p['only_first']}, only by the second {p['only_second']}, exact McNemar "
          f"p = {p['p_two_sided']:.2g}")

# Where the inserted part ended laterally (core_probe.py): o = max(|x|, |y|) of E
# from the hole axis at the episode's end, m. Bins: core clear of the walls
# (o <= 2 mm: the 10 mm core inside the 11.5 mm opening, 0.5 mm allowed for tilt,
# grasp error and contact penetration; a 5 mm foam layer compressed <= 5.5 mm);
# part centre in the opening but the core in the wall (2–11.5 mm); centre outside
# the opening (11.5 mm up to the frame's outer half width 45 mm − the part's half
# side); over or past the frame's 45 mm outer
# edge (o >= 45 mm − half side: "inserted" by depth alone, beside the frame).
BINS = (("core clear of the walls (o <= 2 mm)", 0.002),
        ("centre in the opening, core in the wall (2 < o <= 11.5 mm)", 0.0115),
        ("centre outside the opening, on or in the frame", None),
        ("over or past the frame's outer edge (o >= 45 mm − half side)", "beside"))
HALF_SIDE = {"policy": 0.015, "ic": 0.015, "policy_base": 0.010, "ic_base": 0.010,
             "policy_E1.5e5": 0.015, "ic_E1.5e5": 0.015}
core = {}
for kind, half in HALF_SIDE.items():
    path = HERE / f"core_probe_{kind}.json"
    if not path.exists():
        continue
    wins = [r for r in json.loads(path.read_text()) if r["success"]]
    counts = dict.fromkeys((b[0] for b in BINS), 0)
    for r in wins:
        o = max(abs(v) for v in r["final_lateral_m"])
        if o <= 0.002:
            counts[BINS[0][0]] += 1
        elif o <= 0.0115:
            counts[BINS[1][0]] += 1
        elif o >= 0.045 - half:
            counts[BINS[3][0]] += 1
        else:
            counts[BINS[2][0]] += 1
    core[kind] = {"episodes": len(json.loads(path.read_text())), "inserted": len(wins),
                  "bins": counts}
if core:
    (HERE / "core_table.json").write_text(json.dumps(core, indent=1))
    print()
    print("| probe | inserted | " + " | ".join(b[0] for b in BINS) + " |")
    print("|---|---|" + "---|" * len(BINS))
    for kind, c in core.items():
        print(f"| {kind} | {c['inserted']}/{c['episodes']} | "
              + " | ".join(str(v) for v in c["bins"].values()) + " |")
